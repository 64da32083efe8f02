"""Changes made outside this server (another ``tiptrack serve``, ``tiptrack import`` or ``propose``
on the same workspace) reach every browser within a second.

SQLite's ``data_version`` changes whenever another connection commits, so the watcher reads
one number a tick and only looks further when it moved: the case list (a case imported while
the server runs appears in every browser) and the frames of the cases being reviewed (each
browser compares the revisions with those it shows). Changes made through this server are
told by the session that made them, at once.
"""

from __future__ import annotations

import threading

POLL_INTERVAL_S = 0.3


class WorkspaceWatcher:
    def __init__(self, app, interval_s: float = POLL_INTERVAL_S):
        self.app = app
        self.interval_s = interval_s
        self._version = app.workspace.data_version()
        self._cases = app.case_names()
        self._stopped = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="workspace-watcher", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        while not self._stopped.wait(self.interval_s):
            try:
                self.check()
            except Exception as exc:  # a workspace closing under the watcher: nothing more to watch
                if not self._stopped.is_set():
                    print(f"tiptrack: could not check the workspace for changes: {exc}")

    def check(self) -> None:
        version = self.app.workspace.data_version()
        if version == self._version:
            return
        self._version = version
        names = self.app.case_names()
        if names != self._cases:
            self._cases = names
            self.app.cases_changed()
        with self.app._lock:
            cases = {session.case for session in self.app.sessions.values() if session.case is not None}
        for case in cases:
            self.app.frames_changed(case, None)

    def stop(self) -> None:
        self._stopped.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
