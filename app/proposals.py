"""The propose use case: tracker proposals for one case of a workspace, stored with their flags.

``tiptrack propose`` and the review UI's Propose both call ``propose_case``; they differ only
in where the frames come from and in what they show while the tracker runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from annotations.errors import BadInputError, ConflictError
from annotations.reconciled import TRUSTED_STATES
from annotations.store import Workspace
from tracker.builder import build_tracker
from tracker.propagate import TRACKER_FLAGS, FrameProposal, Propagation, PropagationSettings, propagate


# A case that changed while the tracker ran is tracked again from its new labels, this often.
PROPOSE_ATTEMPTS = 3


@dataclass(frozen=True)
class CaseProposals:
    case: str
    model_version: str
    trusted_boxes: int  # trusted frames with a box (the runs start there)
    result: Propagation
    changed: int  # proposals stored or changed

    @property
    def flagged(self) -> int:
        return sum(1 for proposal in self.result.proposals if proposal.flags)


def checked_weights(weights: str | None) -> str | None:
    if weights is not None and not Path(weights).is_file():
        raise BadInputError("no such weights file", weights)
    return weights


def build_checked_tracker(name: str, weights: str | None, device: str):
    """build_tracker, with a tracker whose code or model cannot load reported as bad input."""
    weights = checked_weights(weights)
    if device == "cuda":
        import torch

        if not torch.cuda.is_available():
            raise BadInputError("CUDA is not available on this machine", "--device")
    try:
        return build_tracker(name, weights=weights, device=device)
    except ImportError as exc:
        raise BadInputError(f"tracker {name!r} cannot be loaded: {exc}", "--tracker") from None


def anchors_of(states) -> dict:
    """Trusted frames: their box, or None where the trusted label says the tip is not visible."""
    return {s.frame: (s.box if s.visible else None) for s in states if s.status in TRUSTED_STATES}


def propose_case(workspace: Workspace, case: str, frames: Sequence[np.ndarray], make_tracker: Callable,
                 model_version: str, settings: PropagationSettings = PropagationSettings(),
                 on_run: Callable[[list[FrameProposal]], None] | None = None) -> CaseProposals:
    """Track from the case's trusted frames and store the proposals and flags.

    Frames that had a proposal (or tracker flags) from an earlier run but get none now, e.g. a
    label corrected since, are cleared so that stale flags do not linger. ``on_run`` is given
    the provisional proposals after each tracker run (the UI shows them as they arrive).

    The proposals are stored only if the case's labels are still those they were tracked from
    (the store's case revision): a case re-imported or decided meanwhile is tracked again, up
    to ``PROPOSE_ATTEMPTS`` times, then ConflictError and nothing stored.
    """
    for attempt in range(1, PROPOSE_ATTEMPTS + 1):
        revision, states = workspace.frame_states_at(case)
        anchors = anchors_of(states)
        trusted_boxes = sum(box is not None for box in anchors.values())
        result = propagate(frames, anchors, make_tracker, settings, on_run=on_run)
        proposed = {p.frame for p in result.proposals}
        records = [(p.frame, p.box, p.confidence, p.flags) for p in result.proposals]
        records += [(s.frame, None, None, ()) for s in states if s.frame not in proposed
                    and (s.proposal is not None or any(flag in s.flags for flag in TRACKER_FLAGS))]
        try:
            changed = workspace.store_proposals(case, model_version, records, expected_case_revision=revision)
        except ConflictError:
            if attempt == PROPOSE_ATTEMPTS:
                raise ConflictError(
                    f"case {case!r} changed under the tracker {PROPOSE_ATTEMPTS} times (re-imported or decided while "
                    "it ran); no proposals were stored, propose again", f"case {case}") from None
            continue
        return CaseProposals(case, model_version, trusted_boxes, result, changed)
    raise AssertionError("unreachable")
