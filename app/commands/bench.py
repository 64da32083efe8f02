"""``tiptrack bench DATA --trackers LIST --out DIR``: trackers side by side on ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from annotations.errors import BadInputError
from app.commands._output import writing
from app.proposals import build_checked_tracker, checked_weights
from tracker.bench import FAILURE_PX, run_bench, write_reports
from tracker.bench_data import read_bench_data
from tracker.builder import TRACKER_NAMES

NAME = "bench"
HELP = "benchmark trackers on sequences with ground truth (synthetic cases or a GOT-10k export)"
DESCRIPTION = f"""\
Run each tracker on every sequence with ground truth under DATA, initialised on the
first frame's true box and never re-initialised, and write to DIR:

  bench.json          per tracker: centre error in px and mm (mean, std, min, max), IoU,
                      failure rate, fps, latency p50/p95; per sequence; frame-wise curves
  bench.md            the same table in Markdown (also printed)
  errors_<seq>.png    frame-wise centre error of all trackers, one plot per sequence

DATA is the output of `tiptrack synth` (case_NNN/run.dcm + ground_truth.json) or of
`tiptrack export --format got10k` (<seq>/ frames + groundtruth.txt, absence.label,
meta_info.ini), or one such folder. Frames where the tip is not visible are tracked
through but not scored. Trackers: {", ".join(TRACKER_NAMES)}."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("data", metavar="DATA", help="folder of synthetic cases or of a GOT-10k-style export")
    parser.add_argument("--trackers", default="all", metavar="LIST",
                        help=f"comma-separated tracker names, or 'all' (default): {', '.join(TRACKER_NAMES)}")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for bench.json, bench.md and the plots")
    parser.add_argument("--weights", metavar="FILE", help="weights for the siamese tracker (default: the shipped weights)")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where the network runs (default cpu)")
    parser.add_argument("--failure-px", type=float, default=FAILURE_PX, metavar="PX",
                        help=f"centre error above which a frame counts as a failure (default {FAILURE_PX:g})")


def _tracker_names(text: str) -> tuple[list[str], bool]:
    """The names asked for, and whether they were asked for by name (not 'all')."""
    if text.strip() == "all":
        return list(TRACKER_NAMES), False
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise BadInputError("no tracker named", "--trackers")
    unknown = [name for name in names if name not in TRACKER_NAMES]
    if unknown:
        raise BadInputError(f"unknown tracker(s) {', '.join(unknown)}; choose from {', '.join(TRACKER_NAMES)}",
                            "--trackers")
    return list(dict.fromkeys(names)), True


def run(args: argparse.Namespace) -> int:
    names, explicit = _tracker_names(args.trackers)
    if Path(args.out).exists() and not Path(args.out).is_dir():  # found before the trackers run, not after
        raise BadInputError("exists and is not a folder", args.out)
    weights = checked_weights(args.weights)
    factories = {}
    for name in names:
        try:
            build_checked_tracker(name, weights, args.device)
        except BadInputError as exc:
            if explicit:
                raise
            print(f"tiptrack: warning: skipping {name}: {exc}", file=sys.stderr)
            continue
        factories[name] = lambda name=name: build_checked_tracker(name, weights, args.device)
    if not factories:
        raise BadInputError("none of the trackers could be loaded", "--trackers")
    sequences = []
    for sequence in read_bench_data(args.data):
        if sequence.first_labelled is None:  # nothing to start the trackers on, nothing to score
            print(f"tiptrack: warning: skipping {sequence.name}: the tip is visible in none of its frames",
                  file=sys.stderr)
        else:
            sequences.append(sequence)
    if not sequences:
        raise BadInputError("no sequence has a frame where the tip is visible", args.data)

    def progress(sequence: str, tracker: str, summary: dict) -> None:
        error = summary["center_error_px"]["mean"]
        shown = "n/a" if error is None else f"{error:.2f} px"
        print(f"  {sequence}: {tracker}: mean centre error {shown}, {summary['fps'] or 0:.0f} fps", file=sys.stderr)

    report = run_bench(sequences, factories, failure_px=args.failure_px, progress=progress)
    report["data"] = str(args.data)
    with writing(args.out, "the benchmark"):
        written = write_reports(report, args.out)
    print(written["table"], end="")
    print(f"-> {written['json']}, {written['markdown']}, {len(written['plots'])} plot(s) in {args.out}")
    return 0
