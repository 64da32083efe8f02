"""Tracker proposals between trusted frames, with the flags a reviewer should see.

Given a run's frames and its trusted labels (``anchors``: frame -> box, or None where
the label says the tip is not visible), the tracker is started on every trusted box
and run forward and backward up to and including the next trusted frame in that
direction, where the run is checked against that frame's label:

- a run whose last box lies within ``landing_px`` of the next trusted box has *landed*:
  the case's own label vouches for it; one that ends more than ``deviation_px`` away has
  missed, and every proposal it gives is flagged ``run_missed_label``;
- an untrusted frame between two trusted boxes gets a forward proposal (from the
  earlier one) and a backward proposal (from the later one). Where only one of the two
  runs landed its proposal is kept, else the one with the higher confidence; when the
  two lie more than ``forward_backward_px`` apart the frame is flagged
  ``forward_backward_disagreement``;
- a proposal is *verified* when both runs landed and agree; a kept proposal below
  ``low_confidence`` is flagged ``low_confidence`` unless it is verified;
- a trusted box that confident runs reach more than ``deviation_px`` away is flagged
  ``tracker_deviation`` (a likely annotation error) and gets the tracker's box as its
  proposal; see ``_deviations`` for how the blame is put on one of two labels.

Frames before the first and after the last trusted box are reached from one side
only and rest on the confidence alone. A trusted "not visible" frame ends a run;
tracking never starts from one. A tracker with a template memory
(tracker.base.TemplateMemory) is shown every other trusted box of the case after each
init: they are views of this case's target.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from annotations.boxes import Box
from annotations.protocol import FLAG_FORWARD_BACKWARD, FLAG_LOW_CONFIDENCE, FLAG_RUN_MISSED_LABEL, FLAG_TRACKER_DEVIATION
from tracker.base import Tracker
from tracker.loop import TrackedFrame, track_frames

FORWARD, BACKWARD = "forward", "backward"
TRACKER_FLAGS = (FLAG_LOW_CONFIDENCE, FLAG_FORWARD_BACKWARD, FLAG_TRACKER_DEVIATION, FLAG_RUN_MISSED_LABEL)


@dataclass(frozen=True)
class PropagationSettings:
    low_confidence: float = 0.8  # calibrated confidence under which a proposal is flagged (docs/tracker.md)
    forward_backward_px: float = 4.0
    deviation_px: float = 5.0
    landing_px: float = 3.0  # a run ending this close to the next trusted box has landed on it


@dataclass(frozen=True)
class FrameProposal:
    frame: int
    box: Box
    confidence: float
    flags: tuple[str, ...]
    direction: str  # the run that gave the kept box: forward or backward
    anchor: int  # the trusted frame that run started from
    forward_backward_px: float | None = None  # centre distance of the two runs' boxes, where both reached
    deviation_px: float | None = None  # at a trusted frame: distance from its label
    verified: bool = False  # both runs reached the frame, agree, and landed on their next trusted box


@dataclass(frozen=True)
class Propagation:
    proposals: list[FrameProposal]  # in frame order
    runs: int  # tracker runs made

    def flagged(self, flag: str) -> list[int]:
        return [p.frame for p in self.proposals if flag in p.flags]


def _run(make_tracker: Callable[[], Tracker], frames: Sequence[np.ndarray], box: Box,
         indices: list[int], memory: list[tuple[np.ndarray, Box]]) -> list[TrackedFrame]:
    return track_frames(make_tracker(), [frames[i] for i in indices], box, indices, memory).frames


def propagate(frames: Sequence[np.ndarray], anchors: Mapping[int, Box | None],
              make_tracker: Callable[[], Tracker], settings: PropagationSettings = PropagationSettings(),
              on_run: Callable[[list[FrameProposal]], None] | None = None) -> Propagation:
    """Proposals for the untrusted frames, and flags; ``on_run`` is given the provisional
    proposals (best so far, without the cross-run deviation check) after every run, so a
    caller can show them as they arrive."""
    count = len(frames)
    trusted = sorted(frame for frame in anchors if 0 <= frame < count)
    reached: dict[int, dict[str, TrackedFrame]] = {}  # frame -> direction -> what that run gave
    origin: dict[tuple[int, str], int] = {}
    landing: dict[tuple[int, str], float] = {}  # (anchor, direction) -> its last box's distance from the next label
    runs = 0
    for position, anchor in enumerate(trusted):
        box = anchors[anchor]
        if box is None:
            continue
        following = trusted[position + 1] if position + 1 < len(trusted) else count
        preceding = trusted[position - 1] if position > 0 else -1
        # Each run goes up to and including the next trusted frame, so that it can be checked there.
        for direction, indices in (
            (FORWARD, list(range(anchor, min(following + 1, count)))),
            (BACKWARD, list(range(anchor, max(preceding - 1, -1), -1))),
        ):
            if len(indices) < 2:
                continue
            runs += 1
            memory = [(frames[other], anchors[other]) for other in trusted
                      if other != anchor and anchors[other] is not None]
            for item in _run(make_tracker, frames, box, indices, memory):
                reached.setdefault(item.frame, {})[direction] = item
                origin[(item.frame, direction)] = anchor
            goal = indices[-1]
            if goal != anchor and goal in anchors and anchors[goal] is not None:
                landing[(anchor, direction)] = reached[goal][direction].box.center_distance(anchors[goal])
            if on_run is not None:
                on_run([_best_of(frame, reached[frame], origin, landing, settings) for frame in sorted(reached)
                        if frame not in anchors])

    deviations = _deviations(anchors, reached, origin, settings)
    proposals = []
    for frame in sorted(reached):
        candidates = reached[frame]
        if frame in anchors:
            if frame in deviations:
                direction, item = deviations[frame]
                proposals.append(FrameProposal(frame, item.box, item.confidence, (FLAG_TRACKER_DEVIATION,), direction,
                                               origin[(frame, direction)],
                                               deviation_px=item.box.center_distance(anchors[frame])))
        else:
            proposals.append(_best_of(frame, candidates, origin, landing, settings))
    return Propagation(proposals, runs)


def _best_of(frame: int, candidates: dict[str, TrackedFrame], origin, landing,
             settings: PropagationSettings) -> FrameProposal:
    ended = {d: landing.get((origin[(frame, d)], d)) for d in candidates}  # None: no label ends the run
    landed = {d: distance is not None and distance <= settings.landing_px for d, distance in ended.items()}
    both = FORWARD in candidates and BACKWARD in candidates
    if both and landed[FORWARD] != landed[BACKWARD]:
        direction = FORWARD if landed[FORWARD] else BACKWARD
    else:
        direction = max(candidates, key=lambda d: candidates[d].confidence)
    best = candidates[direction]
    flags = []
    distance = None
    if both:
        distance = candidates[FORWARD].box.center_distance(candidates[BACKWARD].box)
        if distance > settings.forward_backward_px:
            flags.append(FLAG_FORWARD_BACKWARD)
    if ended[direction] is not None and ended[direction] > settings.deviation_px:
        flags.append(FLAG_RUN_MISSED_LABEL)
    verified = both and all(landed.values()) and distance <= settings.forward_backward_px
    if best.confidence < settings.low_confidence and not verified:
        flags.append(FLAG_LOW_CONFIDENCE)
    return FrameProposal(frame, best.box, best.confidence, tuple(flags), direction, origin[(frame, direction)],
                         forward_backward_px=distance, verified=verified)


def _deviations(anchors, reached, origin, settings: PropagationSettings) -> dict[int, tuple[str, TrackedFrame]]:
    """Trusted boxes that the tracker contradicts: frame -> the most confident contradicting run.

    A run between two trusted boxes that misses its goal says only that one of the two
    is wrong. A trusted box is blamed when every confident run reaching it misses it
    and either two runs (from both sides) miss it, or its one contradicting neighbour
    is not itself blamed from both sides: a wrong label also misleads the runs started
    on it, and those must not get its correct neighbours flagged.
    """
    missed: dict[int, dict[str, TrackedFrame]] = {}
    for frame, label in anchors.items():
        if label is None or frame not in reached:
            continue
        confident = {d: c for d, c in reached[frame].items() if c.confidence >= settings.low_confidence}
        far = {d: c for d, c in confident.items() if c.box.center_distance(label) > settings.deviation_px}
        if far and len(far) == len(confident):
            missed[frame] = far
    both_sides = {frame for frame, far in missed.items() if len(far) >= 2}
    blamed = {}
    for frame, far in missed.items():
        if frame in both_sides or not any(origin[(frame, d)] in both_sides for d in far):
            blamed[frame] = max(far.items(), key=lambda pair: pair[1].confidence)
    return blamed
