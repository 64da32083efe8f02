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
    MOVE,
    NOT_VISIBLE,
    RESIZE,
)
from annotations.reconciled import TRUSTED_STATES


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
NEXT_FLAGGED = ReviewButton("next_flagged", "Next flagged", "N", description="the next flagged frame, most severe first")
PREVIOUS_FLAGGED = ReviewButton("previous_flagged", "Previous flagged", "N", "shift", "back in the severity order")
ACCEPT_STRETCH = ReviewButton("accept_stretch", "Accept unflagged proposals", "P", "shift",
                              "accept the unflagged proposals of the stretch (asks first, with the count)")
CANCEL = ReviewButton("cancel", "Cancel", "escape", description="cancel the batch waiting for confirmation")
NEXT_FRAME = ReviewButton("next_frame", "Next frame", "arrowright", description="one frame on")
PREVIOUS_FRAME = ReviewButton("previous_frame", "Previous frame", "arrowleft", description="one frame back")
FIRST_FRAME = ReviewButton("first_frame", "First frame", "home", description="the first frame of the case")
LAST_FRAME = ReviewButton("last_frame", "Last frame", "end", description="the last frame of the case")
PLAY = ReviewButton("play", "Play or pause", "space", description="play the run (speed and loop in Display)")
FIT = ReviewButton("fit", "Fit view", "F", description="show the whole frame again")
KEY_HELP = ("Keys: **A B C P V K** decide (Shift+P the stretch) | **Z / Y** undo / redo | **N / Shift+N** flagged | "
            "**arrows** step, **Home / End** | **space** play | **F** fit. Drag on the image to draw the box; "
            "drag a handle or inside the box to resize or move it.")

SPOKEN = {
    ACCEPT_A: "accept A",
    ACCEPT_B: "accept B",
    ACCEPT_CONSENSUS: "accept consensus",
    ACCEPT_PROPOSAL: "accept proposal",
    NOT_VISIBLE: "tip not visible",
    CONFIRM: "confirm",
    DRAW: "draw box",
    MOVE: "move box",
    RESIZE: "resize box",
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
    frames: tuple[int, ...] = ()  # every frame the action changed (a batch, an undo of one)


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
    detail = f" {_box_text(state.box)}" if action in (DRAW, MOVE, RESIZE) and state.box is not None else ""
    return Outcome(True, f"Saved: {spoken}, frame {frame}{detail}", state=state, frame=frame, frames=(frame,))


def decide_batch(workspace, case: str, reviewer: str, action: str, revisions: dict[int, int],
                 reason: str | None = None) -> Outcome:
    """The same decision on several frames, all or none, undone as one."""
    spoken = SPOKEN.get(action, action)
    try:
        states = workspace.decide_batch(case, reviewer, action, revisions, reason=reason or None)
    except ConflictError as exc:
        return Outcome(False, f"Not saved: {exc.reason}; nothing of the batch was saved. Count again.", conflict=True)
    except TiptrackError as exc:
        return Outcome(False, f"Not saved: {exc.reason}; nothing of the batch was saved.")
    except Exception as exc:  # nothing is ever reported saved that is not
        return Outcome(False, f"Not saved: {type(exc).__name__}: {exc}; nothing of the batch was saved.")
    frames = tuple(state.frame for state in states)
    return Outcome(True, f"Saved: {spoken} on {len(frames)} frames ({frame_span(frames)}); one Undo takes them back",
                   state=states[-1], frame=frames[-1], frames=frames)


def undo(workspace, case: str, reviewer: str, frames: tuple[int, ...] = ()) -> Outcome:
    return _take_back(workspace.undo, "undo", case, reviewer, frames)


def redo(workspace, case: str, reviewer: str, frames: tuple[int, ...] = ()) -> Outcome:
    return _take_back(workspace.redo, "redo", case, reviewer, frames)


def _take_back(method, name: str, case: str, reviewer: str, frames: tuple[int, ...]) -> Outcome:
    """``frames``: what the store's history said the undo or redo would change (a batch: several)."""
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
    if len(frames) > 1 and state.frame in frames:
        return Outcome(True, f"Saved: {name} of {len(frames)} decisions, frames {frame_span(frames)}", state=state,
                       frame=state.frame, frames=frames)
    return Outcome(True, f"Saved: {name}, frame {state.frame}", state=state, frame=state.frame, frames=(state.frame,))


def frame_span(frames) -> str:
    """Frames as runs, e.g. "1-4, 7, 9-12"."""
    runs: list[list[int]] = []
    for frame in sorted(frames):
        if runs and frame == runs[-1][-1] + 1:
            runs[-1].append(frame)
        else:
            runs.append([frame])
    return ", ".join(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}" for run in runs)


def _box_text(box: Box) -> str:
    return "[" + ", ".join(f"{value:.1f}" for value in box.as_list()) + "]"


class FlaggedCursor:
    """Walks a review queue (frames most severe first) for one reviewer, round and round.

    The first step forward goes to the most severe frame (back: to the least severe). The queue
    shrinks as frames are decided, so the cursor remembers the position it was at: after deciding
    a frame, "next" is the one that has moved into its place. Past either end it wraps around.
    """

    def __init__(self) -> None:
        self.position = -1

    def step(self, queue: list[int], current: int, direction: int) -> int | None:
        if not queue:
            self.position = -1
            return None
        if self.position < 0:
            index = 0 if direction > 0 else -1
        elif current in queue:
            index = queue.index(current) + direction
        elif direction > 0:
            index = self.position  # the frame that moved into the decided one's place
        else:
            index = self.position - 1
        self.position = index % len(queue)
        return queue[self.position]


def review_queue(states) -> list[int]:
    """The frames that need a reviewer, most severe first (then in frame order): the store's order."""
    return [s.frame for s in sorted((s for s in states if s.severity > 0), key=lambda s: (-s.severity, s.frame))]


# Flags that say only that no annotator read the frame: a frame the tracker alone saw carries it.
UNREAD_FLAGS = frozenset({"no_reader"})


def stretch_frames(states, first: int, last: int) -> list[int]:
    """Frames of ``first..last`` whose tracker proposal a reviewer may accept in one go: no label
    in force yet, a proposal the tracker did not flag, and no other flag than "nobody read it"."""
    return [
        s.frame for s in states
        if first <= s.frame <= last and s.proposal is not None and not s.proposal.flags
        and s.status not in TRUSTED_STATES and s.decided_by is None and set(s.flags) <= UNREAD_FLAGS
    ]
