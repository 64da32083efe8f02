"""Reading in the browser: annotator A or B of a case enters their own reading of its frames.

A reviewer who holds the case's ``annotator_a`` or ``annotator_b`` role (the roster) can pick
"Reading as A" (or B) as the screen's mode. A drawn, moved or resized box, or "tip not
visible", is then that side's reading (``Workspace.save_reading``), stored as an imported
LabelMe reading is and reconciled by the protocol in the same way; it is not a decision.
The reader can take their browser reading of a frame back (``Workspace.withdraw_reading``).

Reading is blind: the screen shows the reader's own reading and the image, never the other
side's reading, the consensus, the label in force, the proposal or the flags made from them.
A save checks only the reader's own side (``expected_reading``), so another reader's work
never turns it into a conflict that would tell of it.
"""

from __future__ import annotations

from dataclasses import dataclass

from annotations.boxes import Box
from annotations.errors import ConflictError, TiptrackError
from annotations.readings import NO_READING, ReadingOrigin
from annotations.roster import ANNOTATOR_A, ANNOTATOR_B, CASE_ROLES
from app.ui.actions import Outcome
from app.ui.timeline import legend_html

REVIEW = "Review"
MODE_LABELS = {ANNOTATOR_A: "Reading as A", ANNOTATOR_B: "Reading as B"}
BOX_KEYS = {ANNOTATOR_A: "a", ANNOTATOR_B: "b"}  # the box style (app.ui.inset.BOX_STYLES) of each side
# Timeline colours while reading: what the reader has read, nothing of the other side.
READING_COLORS: dict[str, tuple[int, int, int]] = {
    "read": (245, 150, 30),
    "read_absent": (250, 205, 140),
    "unread": (175, 175, 175),
}
READING_LEGEND = (("read", "your box"), ("read_absent", "your 'not visible'"), ("unread", "not read yet"))


def legend() -> str:
    """The timeline's legend while reading."""
    return legend_html([(READING_COLORS[key], name) for key, name in READING_LEGEND])


def letter(side: str) -> str:
    return side[-1].upper()


def mode_options(roles) -> list[str]:
    """The modes a reviewer may pick on a case: Review, and reading each side they hold."""
    return [REVIEW] + [MODE_LABELS[side] for side in CASE_ROLES if side in roles]


def side_of(mode: str | None) -> str | None:
    """The side a mode reads (None: Review, or a mode that is no mode)."""
    return next((side for side, label in MODE_LABELS.items() if label == mode), None)


def default_mode(roles, remembered: str | None) -> str:
    """The mode a case opens in: the one remembered for it if still allowed, else reading the
    reviewer's own side (blind by default), else Review."""
    options = mode_options(roles)
    if remembered in options:
        return remembered
    return options[1] if len(options) > 1 else REVIEW


@dataclass(frozen=True)
class OwnReading:
    """What a reader may see of a frame: their own side's reading, and nothing else."""

    side: str
    origin: ReadingOrigin | None  # None: not read yet
    box: Box | None  # None with an origin: "tip not visible"

    @property
    def read(self) -> bool:
        return self.origin is not None

    @property
    def checksum(self) -> str:
        """What the store checks a save against (``expected_reading``)."""
        return NO_READING if self.origin is None else self.origin.checksum

    def describe(self) -> str:
        if self.origin is None:
            return "not read yet"
        what = "tip not visible" if self.box is None else "[" + ", ".join(f"{v:.1f}" for v in self.box.as_list()) + "]"
        where = "drawn here" if self.origin.origin == "browser" else f"from the file {self.origin.file}"
        return f"{what} ({where})"


def own_reading(state, side: str) -> OwnReading:
    if side == ANNOTATOR_A:
        return OwnReading(side, state.reading_a, state.a)
    return OwnReading(side, state.reading_b, state.b)


def timeline_statuses(states, side: str) -> list[str]:
    statuses = []
    for state in states:
        mine = own_reading(state, side)
        statuses.append("unread" if not mine.read else "read" if mine.box is not None else "read_absent")
    return statuses


def unread_frames(states, side: str) -> list[int]:
    """The frames the reader has not read yet, in frame order: the reader's queue."""
    return [state.frame for state in states if not own_reading(state, side).read]


def next_unread(states, side: str, current: int, direction: int) -> int | None:
    """The next (``direction`` +1) or previous unread frame from ``current``, round and round."""
    queue = unread_frames(states, side)
    if not queue:
        return None
    if direction > 0:
        return next((frame for frame in queue if frame > current), queue[0])
    return next((frame for frame in reversed(queue) if frame < current), queue[-1])


def spoken(side: str) -> str:
    """How others are told of a reading: who read a frame, never what."""
    return f"reading {letter(side)}"


def save(workspace, case: str, frame: int, reader: str, side: str, boxes: list[Box], *, seen: OwnReading,
         verb: str) -> Outcome:
    """Save the reader's reading of ``side`` (``boxes`` empty: tip not visible), checked against the
    reading of that side they saw."""
    try:
        state = workspace.save_reading(case, frame, reader, side, boxes, expected_reading=seen.checksum)
    except ConflictError as exc:
        return Outcome(False, f"Not saved: {exc.reason}. Showing your reading as it is now.", conflict=True, frame=frame)
    except TiptrackError as exc:
        return Outcome(False, f"Not saved: {exc.reason}", frame=frame)
    except Exception as exc:  # nothing is ever reported saved that is not
        return Outcome(False, f"Not saved: {type(exc).__name__}: {exc}", frame=frame)
    mine = own_reading(state, side)
    return Outcome(True, f"Saved: your reading {letter(side)} of frame {frame} ({verb}): {mine.describe()}",
                   state=state, frame=frame, frames=(frame,))


def take_back(workspace, case: str, frame: int, reader: str, side: str, *, seen: OwnReading) -> Outcome:
    """Take back the reader's browser reading of ``frame``: that side has no reading of it again."""
    try:
        state = workspace.withdraw_reading(case, frame, reader, side, expected_reading=seen.checksum)
    except ConflictError as exc:
        return Outcome(False, f"Not taken back: {exc.reason}. Showing your reading as it is now.", conflict=True,
                       frame=frame)
    except TiptrackError as exc:
        return Outcome(False, f"Not taken back: {exc.reason}", frame=frame)
    except Exception as exc:
        return Outcome(False, f"Not taken back: {type(exc).__name__}: {exc}", frame=frame)
    return Outcome(True, f"Taken back: your reading {letter(side)} of frame {frame}; it is not read now", state=state,
                   frame=frame, frames=(frame,))
