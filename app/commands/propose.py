"""``tiptrack propose WORKSPACE [--case NAME]``: tracker proposals for the review (cli-contract.md)."""

from __future__ import annotations

import argparse
from collections import Counter

from annotations.sequence import open_sequence
from annotations.store import Workspace
from app.proposals import CaseProposals, build_checked_tracker, propose_case
from tracker.builder import TRACKER_NAMES
from tracker.propagate import TRACKER_FLAGS, PropagationSettings

NAME = "propose"
HELP = "track from the trusted frames and store proposals and review flags in a workspace"
DESCRIPTION = """\
For each case of WORKSPACE (or only --case), start the tracker on every trusted label
(double-confirmed or adjudicated) and track forward and backward through the frames
without one, up to the next trusted frame, where each run is checked against that
frame's label: a run ending within --landing-px of it has landed. Each untrusted frame
gets the proposal of the run that landed where only one did, else the one with the best
confidence, stored with that confidence and the tracker's model version; a proposal is
never a label until a reviewer accepts it. Frames are flagged for review:

  low_confidence                 the kept proposal's confidence is below --low-confidence,
                                 unless both runs landed and agree (verified)
  forward_backward_disagreement  the forward and backward proposals are more than
                                 --forward-backward-px apart
  run_missed_label               the run that gave the proposal ended more than
                                 --deviation-px from the next trusted label
  tracker_deviation              a confident run reaches a trusted frame more than
                                 --deviation-px away from its label (a likely annotation
                                 error; the tracker's box is proposed there)

Re-running replaces earlier proposals and clears flags that no longer apply."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    parser.add_argument("--case", metavar="NAME", help="only this case (default: every case)")
    parser.add_argument("--tracker", default="siamese", metavar="NAME",
                        help=f"which tracker: {', '.join(TRACKER_NAMES)} (default siamese)")
    parser.add_argument("--weights", metavar="FILE", help="weights for the siamese tracker (default: the shipped weights)")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where the network runs (default cpu)")
    defaults = PropagationSettings()
    parser.add_argument("--low-confidence", type=float, default=defaults.low_confidence, metavar="C",
                        help=f"flag proposals whose confidence is below C (default {defaults.low_confidence:g})")
    parser.add_argument("--forward-backward-px", type=float, default=defaults.forward_backward_px, metavar="PX",
                        help=f"flag frames whose forward and backward proposals are more than PX apart "
                             f"(default {defaults.forward_backward_px:g})")
    parser.add_argument("--deviation-px", type=float, default=defaults.deviation_px, metavar="PX",
                        help=f"flag trusted frames the tracker passes more than PX from, and the proposals of a run "
                             f"that ends that far from the next trusted label (default {defaults.deviation_px:g})")
    parser.add_argument("--landing-px", type=float, default=defaults.landing_px, metavar="PX",
                        help=f"a run ending within PX of the next trusted label has landed: where both runs landed "
                             f"and agree, a low confidence is not flagged (default {defaults.landing_px:g})")


def run(args: argparse.Namespace) -> int:
    settings = PropagationSettings(args.low_confidence, args.forward_backward_px, args.deviation_px, args.landing_px)
    # One tracker serves every run: ``init`` starts it afresh, and the weights load once.
    tracker = build_checked_tracker(args.tracker, args.weights, args.device)
    with Workspace.open(args.workspace) as workspace:
        cases = [workspace.case(args.case)] if args.case else workspace.cases()
        for case in cases:
            with open_sequence(case.sequence_path, pixel_spacing_mm=case.pixel_spacing_mm) as sequence:
                frames = [sequence.frame(i) for i in range(len(sequence))]
            outcome = propose_case(workspace, case.name, frames, lambda: tracker, tracker.model_version, settings)
            _print_summary(outcome)
    return 0


def _print_summary(outcome: CaseProposals) -> None:
    result = outcome.result
    counts = Counter(flag for p in result.proposals for flag in p.flags)
    flags = ", ".join(f"{flag} {counts[flag]}" for flag in TRACKER_FLAGS)
    print(f"{outcome.case}: {len(result.proposals)} proposal(s) from {outcome.trusted_boxes} trusted box(es) in "
          f"{result.runs} run(s) with {outcome.model_version}; {outcome.changed} stored or changed; flags: {flags}")
