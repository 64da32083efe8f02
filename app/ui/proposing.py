"""Tracker runs from the UI: what ``tiptrack propose`` does for one case, in a worker thread.

The work is the propose use case (``app.proposals.propose_case``), which ``tiptrack propose``
calls too; this module adds the progress shown in every browser on the case, and the refresh
that makes the stored proposals appear there as the tracker runs arrive.
"""

from __future__ import annotations

import threading
import time

from annotations.errors import TiptrackError

UI_TRACKERS = ("ncc", "ncc+kalman", "csrt", "kcf", "mil", "siamese")
DEFAULT_TRACKER = "ncc"  # fast on a CPU; the siamese tracker needs its weights
PROGRESS_INTERVAL_S = 0.15
PARTIAL_INTERVAL_S = 0.5


def tracker_names() -> list[str]:
    from tracker.builder import TRACKER_NAMES

    return [name for name in UI_TRACKERS if name in TRACKER_NAMES] + [
        name for name in TRACKER_NAMES if name not in UI_TRACKERS
    ]


def default_tracker() -> str:
    return DEFAULT_TRACKER


class _CountingTracker:
    """Passes everything to the real tracker and counts the updates, for the progress bar."""

    def __init__(self, tracker, counter: "_Progress"):
        self._tracker = tracker
        self._counter = counter
        self.model_version = tracker.model_version

    def init(self, frame, box):
        return self._tracker.init(frame, box)

    def update(self, frame):
        result = self._tracker.update(frame)
        self._counter.tick()
        return result


class _Progress:
    def __init__(self, app, case: str, expected_updates: int, tracker_name: str):
        self.app, self.case, self.expected, self.tracker_name = app, case, max(expected_updates, 1), tracker_name
        self.done = 0
        self._last = 0.0
        self._lock = threading.Lock()

    def tick(self) -> None:
        with self._lock:
            self.done += 1
            now = time.monotonic()
            if now - self._last < PROGRESS_INTERVAL_S:
                return
            self._last = now
        fraction = min(0.95, self.done / self.expected)
        self.show(fraction, f"Tracking {self.case} with {self.tracker_name}: {self.done} frame updates")

    def show(self, fraction: float, text: str) -> None:
        for session in self.app.sessions_on(self.case):
            session.propose.show_progress(fraction, text)


def run(app, case: str, tracker_name: str) -> None:
    """Propose on ``case``; every browser on it sees progress, then the stored proposals."""
    from app.proposals import anchors_of, build_checked_tracker, propose_case

    try:
        info = app.case_info(case)
        progress = _Progress(app, case, 2 * info.frames, tracker_name)
        progress.show(0.0, f"Loading {case} for {tracker_name}...")
        tracker = build_checked_tracker(tracker_name, None, "cpu")
        model_version = tracker.model_version
        if not any(box is not None for box in anchors_of(app.workspace.frame_states(case)).values()):
            raise TiptrackError("no trusted box to track from: confirm or adjudicate a frame first", case)
        frames = app.frames(case).read_all()
        last_shown = [0.0]

        def show_arrived(proposals) -> None:
            # Provisional proposals are stored (and so shown) as the runs arrive, at most
            # every PARTIAL_INTERVAL_S; the final pass replaces them with the flagged ones.
            if time.monotonic() - last_shown[0] < PARTIAL_INTERVAL_S:
                return
            last_shown[0] = time.monotonic()
            app.workspace.store_proposals(case, model_version, [(p.frame, p.box, p.confidence, p.flags) for p in proposals])
            app.frames_changed(case, None, refresh_view=True)

        outcome = propose_case(app.workspace, case, frames, lambda: _CountingTracker(tracker, progress),
                               model_version, on_run=show_arrived)
        app.frames_changed(case, None, refresh_view=True)
        text = (f"Stored {len(outcome.result.proposals)} proposal(s) for {case} ({outcome.changed} new or changed, "
                f"{outcome.flagged} flagged) from {model_version}.")
    except TiptrackError as exc:
        text = f"Propose failed: {exc}"
    except Exception as exc:  # shown in the browser instead of lost in the server log
        text = f"Propose failed: {type(exc).__name__}: {exc}"
    for session in app.sessions_on(case):
        session.propose.show_done(text)
