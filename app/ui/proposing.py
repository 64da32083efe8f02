"""Tracker runs from the UI: the same proposal function ``tiptrack propose`` uses, in a worker thread."""

from __future__ import annotations

DEFAULT_TRACKER = "ncc"


def tracker_names() -> list[str]:
    return ["ncc", "ncc+kalman", "csrt", "kcf", "siamese"]


def default_tracker() -> str:
    return DEFAULT_TRACKER


def run(app, case: str, tracker_name: str) -> None:
    """Propose on ``case``; every browser on it sees progress and the proposals as they are stored."""
    sessions = app.sessions_on(case)
    for session in sessions:
        session.propose.show_progress(0.0, f"Tracking {case} with {tracker_name}...")
    try:
        raise NotImplementedError("waiting for tracker.propagate")
    except Exception as exc:
        for session in app.sessions_on(case):
            session.propose.show_done(f"Propose failed: {exc}")
