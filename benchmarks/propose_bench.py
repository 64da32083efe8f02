"""What a reviewer gets from ``tiptrack propose``: its proposals and flags on synthetic runs with ground truth.

    python -m benchmarks.propose_bench [--seeds 171910:172010] [--every 5,15,30] [--frames 90]
                                    [--wrong-labels 0.1] [--workers 2] [--json OUT]

Each run's trusted labels are its true boxes on every K-th frame from its first visible tip (a
frame where the tip is hidden is trusted as "not visible", as a confirmed label says), and
``--wrong-labels`` of them are moved 8-20 px off: the slip of an annotator that double
confirmation missed. The shipped tracker proposes every other frame as ``tiptrack propose``
does (``tracker.propagate``, its default settings). For each spacing K:

- proposals on frames where the tip is visible, the share more than 5 px off ("bad"), the share
  flagged, and the share of the bad ones flagged;
- what slips through: bad and unflagged, as a share of all proposals; it is what accepting every
  unflagged proposal would put into the dataset;
- proposals where the tip is hidden (the dataset wants "not visible" there) and the share flagged;
- trusted labels flagged ``tracker_deviation``: the moved ones (the flag's purpose) and the right ones.

A second table gives the same for other bars of ``--low-confidence``, from the same proposals.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import asdict
from typing import NamedTuple

import numpy as np

from annotations.protocol import FLAG_FORWARD_BACKWARD
from tracker.bench import FAILURE_PX
from tracker.propagate import PropagationSettings

BARS = (0.5, 0.8, 0.9, 0.95)  # low_confidence bars of the second table


class Proposed(NamedTuple):
    """One proposal on an untrusted frame, as the figures need it."""
    visible: bool  # the tip is visible there (else the dataset wants "not visible")
    error_px: float | None  # centre error where visible
    confidence: float
    flags: tuple[str, ...]


def trusted_labels(case, every: int, wrong_share: float, seed: int) -> tuple[dict, set[int]]:
    """Every ``every``-th frame from the first visible tip, with its true box (None where the tip
    is hidden), and which of them were moved 8-20 px off."""
    visible = [i for i, v in enumerate(case.visible) if v]
    if not visible:
        return {}, set()
    rng = np.random.default_rng(seed)
    anchors, moved = {}, set()
    size = case.frames[0].shape[1], case.frames[0].shape[0]
    for frame in range(visible[0], len(case.frames), every):
        box = case.boxes[frame] if case.visible[frame] else None
        if box is not None and rng.uniform() < wrong_share:
            angle, distance = rng.uniform(0, 2 * np.pi), rng.uniform(8.0, 20.0)
            shifted = box.translated(distance * np.cos(angle), distance * np.sin(angle))
            if shifted.is_inside(*size):
                box = shifted
                moved.add(frame)
        anchors[frame] = box
    return anchors, moved


def propose_run(tracker, case, every: int, wrong_share: float, seed: int) -> dict:
    """One run's proposals (``Proposed``) and how many of its trusted labels, moved and right, were
    flagged ``tracker_deviation``."""
    from tracker.propagate import propagate

    anchors, moved = trusted_labels(case, every, wrong_share, seed)
    if not any(box is not None for box in anchors.values()):
        return {"proposals": [], "moved": 0, "moved_flagged": 0, "right": 0, "right_flagged": 0}
    result = propagate(case.frames, anchors, lambda: tracker)
    proposed = []
    deviating = set()  # trusted frames: propagate proposes there only when it flags the label
    for proposal in result.proposals:
        if proposal.frame in anchors:
            deviating.add(proposal.frame)
            continue
        shown = bool(case.visible[proposal.frame])
        error = proposal.box.center_distance(case.boxes[proposal.frame]) if shown else None
        proposed.append(Proposed(shown, error, proposal.confidence, proposal.flags))
    labelled = {frame for frame, box in anchors.items() if box is not None}
    return {"proposals": proposed, "moved": len(moved), "moved_flagged": len(moved & deviating),
            "right": len(labelled - moved), "right_flagged": len((labelled - moved) & deviating)}


def _runs(job: tuple[list[int], int, list[int], float]) -> dict[int, dict[int, dict]]:
    """One worker: its share of the runs, each generated once and proposed at every spacing."""
    from annotations.synthetic import generate_case
    from tracker.runtime import SiameseTracker

    seeds, frames, spacings, wrong_share = job
    tracker = SiameseTracker(num_threads=1)
    results = {}
    for seed in seeds:
        case = generate_case(seed, frames=frames, size=512)
        results[seed] = {every: propose_run(tracker, case, every, wrong_share, seed) for every in spacings}
    return results


def figures(runs: list[dict], low_confidence: float, forward_backward: bool = True) -> dict:
    """The first table's figures over ``runs``, with the flags they would have under a bar of
    ``low_confidence`` (and without the forward-backward flag when ``forward_backward`` is False)."""
    proposed = [item for run in runs for item in run["proposals"]]
    shown = [item for item in proposed if item.visible]
    hidden = [item for item in proposed if not item.visible]

    def flagged(item: Proposed) -> bool:
        return (forward_backward and FLAG_FORWARD_BACKWARD in item.flags) or item.confidence < low_confidence

    bad = [item for item in shown if item.error_px > FAILURE_PX]
    unflagged_errors = [item.error_px for item in shown if not flagged(item)]
    return {
        "proposals": len(shown),
        "bad": _share(len(bad), len(shown)),
        "flagged": _share(sum(map(flagged, shown)), len(shown)),
        "bad_flagged": _share(sum(map(flagged, bad)), len(bad)),
        "slips_through": _share(len(bad) - sum(map(flagged, bad)), len(shown)),
        "mean_error_unflagged_px": round(float(np.mean(unflagged_errors)), 3) if unflagged_errors else None,
        "hidden_proposals": len(hidden),
        "hidden_flagged": _share(sum(map(flagged, hidden)), len(hidden)),
        "moved_labels": sum(run["moved"] for run in runs),
        "moved_flagged": _share(sum(run["moved_flagged"] for run in runs), sum(run["moved"] for run in runs)),
        "right_labels_flagged": _share(sum(run["right_flagged"] for run in runs), sum(run["right"] for run in runs)),
    }


def _share(part: int, whole: int) -> float | None:
    return round(part / whole, 4) if whole else None


def measure(seeds: list[int], spacings: list[int], frames: int = 90, wrong_share: float = 0.0,
            workers: int = 1) -> dict:
    """Both tables' figures: per spacing at the default settings, and per spacing and bar."""
    from benchmarks.evaluate import map_in_processes

    jobs = [(seeds[k::workers], frames, spacings, wrong_share) for k in range(max(workers, 1))]
    parts = [_runs(jobs[0])] if workers <= 1 else map_in_processes(_runs, jobs)
    by_seed = {seed: result for part in parts for seed, result in part.items()}
    default = PropagationSettings().low_confidence
    report = {"seeds": seeds, "frames_per_case": frames, "wrong_labels": wrong_share,
              "failure_px": FAILURE_PX, "settings": asdict(PropagationSettings()), "spacings": {}}
    for every in spacings:
        runs = [by_seed[seed][every] for seed in seeds]
        report["spacings"][every] = {"default": figures(runs, default),
                                     "bars": {bar: figures(runs, bar) for bar in BARS},
                                     "confidence_alone": figures(runs, default, forward_backward=False)}
    return report


def markdown(report: dict) -> str:
    lines = ["| trusted every | proposals | bad (> 5 px) | flagged | bad flagged | slips through | "
             "mean px unflagged | hidden proposals | hidden flagged | moved labels flagged | right labels flagged |",
             "|" + "---|" * 11]
    for every, entry in report["spacings"].items():
        row = entry["default"]
        lines.append(f"| {every} | {row['proposals']} | {_pc(row['bad'])} | {_pc(row['flagged'])} | "
                     f"{_pc(row['bad_flagged'])} | {_pc(row['slips_through'])} | {row['mean_error_unflagged_px']} | "
                     f"{row['hidden_proposals']} | {_pc(row['hidden_flagged'])} | "
                     f"{_pc(row['moved_flagged'])} of {row['moved_labels']} | {_pc(row['right_labels_flagged'])} |")
    lines += ["", "| trusted every | low-confidence bar | flagged | bad flagged | slips through | hidden flagged |",
              "|" + "---|" * 6]
    for every, entry in report["spacings"].items():
        rows = [(str(bar), row) for bar, row in entry["bars"].items()]
        rows.append((f"{PropagationSettings().low_confidence}, without forward-backward", entry["confidence_alone"]))
        for bar, row in rows:
            lines.append(f"| {every} | {bar} | {_pc(row['flagged'])} | {_pc(row['bad_flagged'])} | "
                         f"{_pc(row['slips_through'])} | {_pc(row['hidden_flagged'])} |")
    return "\n".join(lines)


def _pc(value) -> str:
    return "-" if value is None else f"{100 * value:.2f} %"


def main(argv: list[str] | None = None) -> int:
    from benchmarks.evaluate import parse_seeds

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", default="171910:172010", help="synthetic seeds, as benchmarks.evaluate takes them")
    parser.add_argument("--every", default="5,15,30", help="spacings of the trusted labels, frames (comma-separated)")
    parser.add_argument("--frames", type=int, default=90, help="frames per synthetic run")
    parser.add_argument("--wrong-labels", type=float, default=0.0, help="share of trusted labels moved 8-20 px off")
    parser.add_argument("--workers", type=int, default=1, help="processes of one thread that share the runs")
    parser.add_argument("--json", default=None, help="write the figures to this JSON file")
    args = parser.parse_args(argv)
    spacings = [int(v) for v in args.every.split(",")]
    if any(every < 2 for every in spacings) or not 0.0 <= args.wrong_labels <= 1.0:
        parser.error("--every takes spacings of 2 frames or more, --wrong-labels a share in [0, 1]")
    report = measure(parse_seeds(args.seeds), spacings, args.frames, args.wrong_labels, args.workers)
    print(markdown(report))
    if args.json:
        from annotations.atomic import write_json_atomic
        write_json_atomic(args.json, report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
