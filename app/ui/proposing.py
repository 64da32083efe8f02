"""Tracker runs from the UI: what ``tiptrack propose`` does for one case, in a worker thread.

The work is the propose use case (``app.proposals.propose_case``), which ``tiptrack propose``
calls too, with the same default tracker (the shipped Siamese network). This module adds the
progress shown in every browser on the case and the provisional proposals: while the tracker
runs, each browser shows the proposals of this run as they arrive and none of the earlier
run's (``ProposeRun``); the store receives the new proposals at the end, in one transaction,
so old and new never mix there either.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

from annotations.errors import TiptrackError

UI_TRACKERS = ("siamese", "ncc", "ncc+kalman", "csrt", "kcf", "mil")
DEFAULT_TRACKER = "siamese"  # the shipped network, as ``tiptrack propose`` uses
PROGRESS_INTERVAL_S = 0.15
PARTIAL_INTERVAL_S = 0.5


def tracker_names() -> list[str]:
    from tracker.builder import TRACKER_NAMES

    return [name for name in UI_TRACKERS if name in TRACKER_NAMES] + [
        name for name in TRACKER_NAMES if name not in UI_TRACKERS
    ]


def default_tracker() -> str:
    return DEFAULT_TRACKER


@dataclass
class ProposeRun:
    """A tracker run in progress on a case: what browsers show instead of the stored proposals."""

    tracker_name: str
    model_version: str = ""  # known once the tracker is loaded
    proposals: dict = field(default_factory=dict)  # frame -> tracker.propagate.FrameProposal, provisional

    def describe(self) -> str:
        return self.model_version or self.tracker_name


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
    """Propose on ``case``; every browser on it sees progress, the run's proposals, then the stored ones."""
    from app.proposals import anchors_of, build_checked_tracker, propose_case

    current = ProposeRun(tracker_name)
    app.runs[case] = current
    app.frames_changed(case, None)  # the earlier run's proposals leave every view
    try:
        info = app.case_info(case)
        progress = _Progress(app, case, 2 * info.frames, tracker_name)
        progress.show(0.0, f"Loading {case} for {tracker_name}...")
        tracker = build_checked_tracker(tracker_name, None, "cpu")
        current.model_version = tracker.model_version
        if not any(box is not None for box in anchors_of(app.workspace.frame_states(case)).values()):
            raise TiptrackError("no trusted box to track from: confirm or adjudicate a frame first", case)
        frames = app.frames(case).read_all()
        last_shown = [0.0]

        def show_arrived(proposals) -> None:
            current.proposals = {p.frame: p for p in proposals}
            if time.monotonic() - last_shown[0] >= PARTIAL_INTERVAL_S:
                last_shown[0] = time.monotonic()
                app.frames_changed(case, None)

        outcome = propose_case(app.workspace, case, frames, lambda: _CountingTracker(tracker, progress),
                               current.model_version, on_run=show_arrived)
        text = (f"Stored {len(outcome.result.proposals)} proposal(s) for {case} ({outcome.changed} new or changed, "
                f"{outcome.flagged} flagged) from {current.model_version}.")
    except TiptrackError as exc:
        text = f"Propose failed: {exc}"
    except Exception as exc:  # shown in the browser instead of lost in the server log
        text = f"Propose failed: {type(exc).__name__}: {exc}"
    finally:
        app.runs.pop(case, None)
    app.frames_changed(case, None)
    for session in app.sessions_on(case):
        session.propose.show_done(text)
