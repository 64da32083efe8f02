"""The Tracker tab: run the tracker over the case (as ``tiptrack propose`` does) with progress.

The run happens in a background thread owned by the app, one per case at a time,
so other browsers keep working; proposals are stored in batches while it runs and
every browser on the case sees them appear.
"""

from __future__ import annotations


class ProposePanel:
    def __init__(self, session, gui):
        self.session = session
        self.tracker = gui.add_dropdown("Tracker", options=list(session.app.tracker_names()),
                                        initial_value=session.app.default_tracker())
        self.button = gui.add_button("Propose", hint="track from the confirmed frames and store proposals for review")
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.message = gui.add_markdown("Proposals are suggestions: they become labels only when accepted.")
        self.button.on_click(lambda _event: self.start())

    def start(self) -> None:
        session = self.session
        if session.case is None:
            self.message.content = "No case is open."
            return
        started = session.app.start_propose(session.case, self.tracker.value, started_by=session)
        if not started:
            self.message.content = f"The tracker is already running on {session.case}."

    # Called by the app from its worker thread, for every session on the case.
    def show_progress(self, fraction: float, text: str) -> None:
        self.progress.visible = True
        self.progress.value = max(0.0, min(100.0, 100.0 * fraction))
        self.message.content = text
        self.button.disabled = True

    def show_done(self, text: str) -> None:
        self.progress.value = 100.0
        self.progress.visible = False
        self.button.disabled = False
        self.message.content = text
