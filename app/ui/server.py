"""The review server: one workspace, one viser server, one session per browser.

``ReviewApp`` owns what browsers share: the workspace store, the frames of each
open case (decoded and encoded ahead, ``app.ui.frames``), the tracker runs and the
watcher that tells every browser of changes made elsewhere (``app.ui.watcher``).
Everything a browser sees or does goes through its own ``ClientSession``.

Access: bound to loopback nothing more is asked; on any other host a token is
required (``access_token``), and a browser sees nothing of the workspace until
it has entered it.
"""

from __future__ import annotations

import ipaddress
import secrets
import threading
from concurrent.futures import ThreadPoolExecutor

import viser

from annotations.errors import BadInputError
from annotations.store import Workspace
from app.ui.client_state import ClientSession
from app.ui.frames import FrameSource
from app.ui.watcher import WorkspaceWatcher

LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost"}


def is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def access_token(host: str, token: str | None) -> tuple[str | None, bool]:
    """The token browsers must enter (None: none needed) and whether it was generated here."""
    if token is not None:
        if not token.strip():
            raise BadInputError("the access token must not be empty", "--token")
        return token.strip(), False
    if is_loopback(host):
        return None, False
    return secrets.token_urlsafe(12), True


class ReviewApp:
    def __init__(self, workspace_path, *, host: str = "127.0.0.1", port: int = 8080, token: str | None = None,
                 verbose: bool = False):
        self.workspace = Workspace.open(workspace_path)
        self.token = token
        self.running = True
        self._lock = threading.RLock()
        self._sources: dict[str, FrameSource] = {}
        self._infos: dict = {}
        self._jobs: dict[str, threading.Thread] = {}
        self.runs: dict = {}  # case -> the tracker run in progress there (app.ui.proposing.ProposeRun)
        self.sessions: dict[int, ClientSession] = {}
        # Other browsers are told of changes from here, never from inside the acting
        # session's lock: two reviewers acting at once would otherwise wait on each other.
        self._notifier = ThreadPoolExecutor(max_workers=1, thread_name_prefix="notify")
        self.server = viser.ViserServer(host=host, port=port, label="tiptrack review", verbose=verbose)
        self.server.on_client_connect(self._connected)
        self.server.on_client_disconnect(self._disconnected)
        self.watcher = WorkspaceWatcher(self)

    # --- lifecycle ----------------------------------------------------------------
    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def url(self) -> str:
        host = self.server.get_host()
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        if ":" in shown:
            shown = f"[{shown}]"
        return f"http://{shown}:{self.port}/"

    def _connected(self, client) -> None:
        session = ClientSession(self, client)
        with self._lock:
            self.sessions[client.client_id] = session
        session.start()

    def _disconnected(self, client) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def stop(self) -> None:
        if not self.running:  # stopped already
            return
        self.running = False
        self.watcher.stop()
        self._notifier.shutdown(wait=True, cancel_futures=True)
        self.server.stop()
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for session in sessions:  # their pending refreshes must not reach the closed workspace
            session.close()
        with self._lock:
            for source in self._sources.values():
                source.close()
                source.sequence.close()
            self._sources.clear()
        self.workspace.close()

    # --- shared data --------------------------------------------------------------
    def case_names(self) -> list[str]:
        return [info.name for info in self.workspace.cases()]

    def case_info(self, case: str):
        with self._lock:
            if case not in self._infos:
                self._infos[case] = self.workspace.case(case)
            return self._infos[case]

    def frames(self, case: str) -> FrameSource:
        """The shared, encoded-ahead frames of a case (opened on first use)."""
        from annotations.sequence import open_sequence

        with self._lock:
            source = self._sources.get(case)
            if source is None:
                source = FrameSource(open_sequence(self.case_info(case).sequence_path))
                self._sources[case] = source
            return source

    def sessions_on(self, case: str) -> list[ClientSession]:
        with self._lock:
            return [session for session in self.sessions.values() if session.case == case]

    def frames_changed(self, case: str, frames: list[int] | None, *, by=None, notice: str | None = None) -> None:
        """Tell every other browser on ``case`` (``frames`` None: any frame may have changed): each shows
        the new state of its open frame and timeline, with ``notice`` (who did what) when that frame changed.
        Two reviewers acting at the same moment still meet the store's revision check."""
        for session in self.sessions_on(case):
            if session is not by:
                self._notifier.submit(_tell, session, frames, notice)

    def cases_changed(self) -> None:
        """A case was imported or removed while the server runs: every browser's case list follows."""
        with self._lock:
            self._infos.clear()
            sessions = list(self.sessions.values())
        names = self.case_names()
        for session in sessions:
            self._notifier.submit(_tell_cases, session, names)

    # --- tracker runs -------------------------------------------------------------
    def tracker_names(self) -> list[str]:
        from app.ui import proposing

        return proposing.tracker_names()

    def default_tracker(self) -> str:
        from app.ui import proposing

        return proposing.default_tracker()

    def start_propose(self, case: str, tracker_name: str, *, started_by=None) -> bool:
        """Start a tracker run on ``case`` in the background; False when one is already running there."""
        from app.ui import proposing

        with self._lock:
            job = self._jobs.get(case)
            if job is not None and job.is_alive():
                return False
            job = threading.Thread(
                target=proposing.run, args=(self, case, tracker_name), name=f"propose-{case}", daemon=True
            )
            self._jobs[case] = job
        job.start()
        return True


def _tell(session, frames, notice) -> None:
    try:
        session.frames_changed(frames, notice=notice)
    except Exception as exc:  # a browser that just left: nothing to update
        print(f"tiptrack: could not update a browser: {exc}")


def _tell_cases(session, names) -> None:
    try:
        session.cases_changed(names)
    except Exception as exc:  # a browser that just left: nothing to update
        print(f"tiptrack: could not update a browser: {exc}")
