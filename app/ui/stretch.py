"""Accepting a stretch of proposals at once: "Accept unflagged proposals from frame i to j".

The stretch is the frames the reviewer has seen in the case (played or stepped through; a frame
jumped over is left out) unless they typed a span. The first press counts the frames whose proposal may be accepted so
(``actions.stretch_frames``: no label yet, nothing flagged) and asks; a second press accepts
exactly those, as one batch that one Undo takes back. A count goes stale when any of its frames
changes, or after ``PENDING_S``: then it is dropped and has to be made again.
"""

from __future__ import annotations

import threading

from annotations.protocol import ACCEPT_PROPOSAL
from app.ui import actions
from app.ui.review_panel import update

PENDING_S = 30.0


class Stretch:
    def __init__(self, session):
        self.session = session
        self.seen: set[int] = set()  # frames of the case shown to this reviewer
        self.typed = False  # the reviewer typed the stretch's frames
        self.pending = None  # (frames, revisions, timer) of a count waiting for confirmation

    def reset(self) -> None:
        self.cancel(quiet=True)
        self.seen, self.typed = set(), False

    def span(self) -> tuple[int, int]:
        review = self.session.review
        if self.typed:
            first, last = int(review.stretch_from.value), int(review.stretch_to.value)
            return min(first, last), max(first, last)
        return (min(self.seen), max(self.seen)) if self.seen else (0, 0)

    def edited(self) -> None:
        with self.session._lock:
            self.typed = True
            self.cancel(quiet=True)
            self.render()

    def frames(self) -> list[int]:
        """The frames a press would accept: of the typed span, or those of the seen span actually seen."""
        session = self.session
        if session.case in session.app.runs:  # the run's proposals are not stored yet
            return []
        frames = actions.stretch_frames(session.states, *self.span())
        return frames if self.typed else [frame for frame in frames if frame in self.seen]

    def render(self) -> None:
        first, last = self.span()
        review = self.session.review
        if self.session.reading is not None:
            review.show_stretch_off("Proposals are accepted in Review mode, not while reading.")
            return
        if not self.typed:
            update(review.stretch_from, value=first)
            update(review.stretch_to, value=last)
        review.show_stretch(first, last, self.frames(), pending=self.pending is not None)

    def press(self) -> None:
        """First press: count and ask; second press (nothing changed meanwhile): accept them."""
        session = self.session
        with session._lock:
            if session.case is None:
                return
            session.playback.stop()
            if session.reading is not None:
                session.say("Not saved: proposals are accepted in Review mode, not while reading.")
                return
            if session.case in session.app.runs:
                session.say("The tracker is running on this case; accept its proposals when they are stored.")
                return
            frames = self.frames()
            revisions = {frame: session.states[frame].revision for frame in frames}
            if self.pending is not None and self.pending[1] == revisions:
                self.cancel(quiet=True)
                outcome = actions.decide_batch(session.app.workspace, session.case, session.reviewer, ACCEPT_PROPOSAL,
                                               revisions, reason=session.review.reason.value.strip())
                session.acknowledge(outcome, "accept proposals")
                return
            self.cancel(quiet=True)
            first, last = self.span()
            if not frames:
                session.say(f"No unflagged proposal to accept in frames {first}-{last}.")
                self.render()
                return
            timer = threading.Timer(PENDING_S, self.cancel)
            timer.daemon = True
            self.pending = (frames, revisions, timer)
            timer.start()
            flagged = sum(1 for s in session.states if first <= s.frame <= last and s.severity > 0) - len(frames)
            session.say(f"Accept the tracker's proposals on {len(frames)} frames ({actions.frame_span(frames)})? "
                        f"Press Shift+P again or Confirm to accept them, Escape to cancel. "
                        f"{max(flagged, 0)} flagged frame(s) of the stretch are left for you.")
            self.render()

    def cancel(self, quiet: bool = False) -> None:
        with self.session._lock:
            pending, self.pending = self.pending, None
            if pending is None:
                return
            pending[2].cancel()
            if not quiet:
                self.session.say("Stretch accept cancelled: nothing saved.")
                self.render()

    def changed(self, frames) -> None:
        """Frames changed elsewhere: a count that included any of them is no longer what was asked."""
        if self.pending is not None and set(frames) & set(self.pending[1]):
            self.cancel(quiet=True)
            self.session.say("The stretch changed meanwhile: count again (Shift+P).")
