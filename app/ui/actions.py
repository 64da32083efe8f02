"""Review actions: what each button and hotkey does, as calls on the workspace store.

No protocol logic lives here: the store decides what an action means and refuses
the impossible ones; this module only names the actions, passes the revision the
reviewer saw (so that two reviewers never silently overwrite each other) and
turns the store's answer into a line for the reviewer.
"""

from __future__ import annotations

from dataclasses import dataclass

from annotations.boxes import Box
from annotations.errors import ConflictError, TiptrackError
from annotations.protocol import (
    ACCEPT_A,
    ACCEPT_B,
    ACCEPT_CONSENSUS,
    ACCEPT_PROPOSAL,
    CONFIRM,
    DRAW,
    NOT_VISIBLE,
)


@dataclass(frozen=True)
class ReviewButton:
    action: str
    label: str  # the exact button label (scripts and assistive tools find buttons by it)
    hotkey: str
    modifier: str | None = None
    description: str = ""


DECISION_BUTTONS = (
    ReviewButton(ACCEPT_A, "Accept A", "A", description="take annotator A's box"),
    ReviewButton(ACCEPT_B, "Accept B", "B", description="take annotator B's box"),
    ReviewButton(ACCEPT_CONSENSUS, "Accept consensus", "C", description="take the mean of A and B"),
    ReviewButton(ACCEPT_PROPOSAL, "Accept proposal", "P", description="take the tracker's box"),
    ReviewButton(NOT_VISIBLE, "Tip not visible", "V", description="no tip to see on this frame"),
    ReviewButton(CONFIRM, "Confirm", "K", description="confirm the single reading as second reader"),
)
UNDO = ReviewButton("undo", "Undo", "Z", description="take back your latest decision in this case")
REDO = ReviewButton("redo", "Redo", "Y", description="bring back your latest undone decision")
NEXT_FLAGGED = ReviewButton("next_flagged", "Next flagged", "N", description="most severe flagged frame after this one")
PREVIOUS_FLAGGED = ReviewButton("previous_flagged", "Previous flagged", "N", "shift", "back in the severity order")

SPOKEN = {
    ACCEPT_A: "accept A",
    ACCEPT_B: "accept B",
    ACCEPT_CONSENSUS: "accept consensus",
    ACCEPT_PROPOSAL: "accept proposal",
    NOT_VISIBLE: "tip not visible",
    CONFIRM: "confirm",
    DRAW: "draw box",
    "undo": "undo",
    "redo": "redo",
}


@dataclass(frozen=True)
class Outcome:
    """The store's answer to one action, ready to show."""

    ok: bool
    message: str
    state: object | None = None  # the FrameState now in force, when known
    conflict: bool = False
    frame: int | None = None


def decide(workspace, case: str, frame: int, reviewer: str, action: str, *, expected_revision: int,
           box: Box | None = None, reason: str | None = None) -> Outcome:
    """One decision, written (audit log included) before this returns."""
    spoken = SPOKEN.get(action, action)
    try:
        state = workspace.decide(
            case, frame, reviewer, action, box=box, reason=reason or None, expected_revision=expected_revision
        )
    except ConflictError as exc:
        return Outcome(False, f"Not saved: {exc.reason}. Showing the current state.", conflict=True, frame=frame)
    except TiptrackError as exc:  # refused by the protocol, or the workspace could not take the write
        return Outcome(False, f"Not saved: {exc.reason}", frame=frame)
    except Exception as exc:  # nothing is ever reported saved that is not
        return Outcome(False, f"Not saved: {type(exc).__name__}: {exc}", frame=frame)
    detail = f" {_box_text(state.box)}" if action == DRAW and state.box is not None else ""
    return Outcome(True, f"Saved: {spoken}, frame {frame}{detail}", state=state, frame=frame)


def undo(workspace, case: str, reviewer: str) -> Outcome:
    return _take_back(workspace.undo, "undo", case, reviewer)


def redo(workspace, case: str, reviewer: str) -> Outcome:
    return _take_back(workspace.redo, "redo", case, reviewer)


def _take_back(method, name: str, case: str, reviewer: str) -> Outcome:
    try:
        state = method(case, reviewer)
    except ConflictError as exc:
        return Outcome(False, f"Not saved: {exc.reason}", conflict=True)
    except TiptrackError as exc:
        return Outcome(False, f"Not saved: {exc.reason}")
    except Exception as exc:
        return Outcome(False, f"Not saved: {type(exc).__name__}: {exc}")
    if state is None:
        return Outcome(False, f"Nothing to {name} for {reviewer} in this case")
    return Outcome(True, f"Saved: {name}, frame {state.frame}", state=state, frame=state.frame)


def _box_text(box: Box) -> str:
    return "[" + ", ".join(f"{value:.1f}" for value in box.as_list()) + "]"


class FlaggedCursor:
    """Walks a review queue (frames most severe first) for one reviewer.

    The first step goes to the most severe frame. The queue shrinks as frames are
    decided, so the cursor remembers the position it was at: after deciding a frame,
    "next" is the one that has moved into its place.
    """

    def __init__(self) -> None:
        self.position = -1

    def step(self, queue: list[int], current: int, direction: int) -> int | None:
        if not queue:
            self.position = -1
            return None
        if self.position < 0:
            index = 0 if direction > 0 else len(queue) - 1  # a fresh walk starts at the most severe
        elif current in queue:
            index = queue.index(current) + direction
        elif direction > 0:
            index = self.position if 0 <= self.position < len(queue) else 0
        else:
            index = min(self.position, len(queue)) - 1
        if not 0 <= index < len(queue):
            return None
        self.position = index
        return queue[index]
