"""The Tracker tab: run the tracker over the case (as ``tiptrack propose`` does) with progress.

The run happens in a background thread owned by the app, one per case at a time,
so other browsers keep working; every browser on the case sees the run's proposals
appear (the earlier run's are hidden meanwhile) and the stored ones at the end. The
tracker chosen is the shipped Siamese network unless the reviewer picked another,
which their browser remembers.
"""

from __future__ import annotations

from collections import Counter


class ProposePanel:
    def __init__(self, session, gui, tracker: str | None = None):
        self.session = session
        names = list(session.app.tracker_names())
        chosen = tracker if tracker in names else session.app.default_tracker()
        self.tracker = gui.add_dropdown("Tracker", options=names, initial_value=chosen,
                                        hint=f"default {session.app.default_tracker()}: the shipped network")
        self.button = gui.add_button("Propose", hint="track from the trusted frames and store proposals for review")
        self.progress = gui.add_progress_bar(0.0, visible=False, animated=True)
        self.made_by = gui.add_markdown("")
        self.message = gui.add_markdown("Proposals are suggestions: they become labels only when accepted.")
        self.button.on_click(lambda _event: self.start())
        self.tracker.on_update(self._chosen)

    def _chosen(self, event) -> None:
        if event.client is not None:
            self.session.place.remember(tracker=self.tracker.value)

    def start(self) -> None:
        session = self.session
        if session.case is None:
            self.message.content = "No case is open."
            return
        started = session.app.start_propose(session.case, self.tracker.value, started_by=session)
        if not started:
            self.message.content = f"The tracker is already running on {session.case}."

    def show_models(self, states) -> None:
        """Which trackers made the stored proposals of the case, and how many each."""
        counts = Counter(s.proposal.model_version for s in states if s.proposal is not None)
        text = "; ".join(f"{count} by {model}" for model, count in counts.most_common())
        content = f"Proposals in this case: {text}." if counts else "No proposals stored in this case yet."
        if self.made_by.content != content:
            self.made_by.content = content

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
