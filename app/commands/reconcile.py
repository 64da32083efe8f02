"""``tiptrack reconcile SEQUENCE --a DIR --b DIR --json OUT`` (cli-contract.md)."""

from __future__ import annotations

import argparse
import sys

from annotations.atomic import write_json_atomic
from annotations.case_files import problem_frame_flags, read_case_files
from annotations.protocol import Thresholds, compare_sequence, summarize
from app.commands._output import writing

NAME = "reconcile"
HELP = "compare two annotators' LabelMe folders frame by frame (double-confirmation protocol)"
DESCRIPTION = """\
Match the LabelMe files of two annotators to the frames of SEQUENCE (by the frame
index in their imagePath or file name) and decide every frame:

  confirmed         both drew a tip box and they agree (box = the mean of the two)
  confirmed_absent  both files exist and neither has a tip shape
  disagreement      both drew a box and they do not agree
  single_a/single_b only one annotator drew a box
  unlabeled         nobody drew a box (and not both said "no tip")

Two boxes agree when their centres are at most --max-center-mm apart (--max-center-px
when the pixel spacing is unknown), their IoU is at least --min-iou and their size
ratio is at most --max-size-ratio. Files that cannot be used are listed under
"problems" (and on stderr); the job goes on without them."""


# The Thresholds fields the command line sets (argparse dest names).
THRESHOLD_OPTIONS = ("max_center_mm", "max_center_px", "min_iou", "max_size_ratio")


def add_threshold_arguments(parser: argparse.ArgumentParser) -> None:
    defaults = Thresholds()
    parser.add_argument("--max-center-mm", metavar="X", type=float, default=None,
                        help=f"largest centre distance in mm for agreement when the spacing is known (default {defaults.max_center_mm})")
    parser.add_argument("--max-center-px", metavar="X", type=float, default=None,
                        help=f"largest centre distance in px when the spacing is unknown (default {defaults.max_center_px})")
    parser.add_argument("--min-iou", metavar="Y", type=float, default=None,
                        help=f"smallest IoU for agreement (default {defaults.min_iou})")
    parser.add_argument("--max-size-ratio", metavar="R", type=float, default=None,
                        help=f"largest linear size ratio sqrt(larger area / smaller) for agreement (default {defaults.max_size_ratio})")


def thresholds_from_arguments(args: argparse.Namespace) -> Thresholds:
    """The defaults, with every threshold option that was given."""
    return Thresholds.from_options(**{key: getattr(args, key) for key in THRESHOLD_OPTIONS})


def state_counts(summary: dict[str, int]) -> str:
    """``confirmed 80, disagreement 3, ...`` for the closing line."""
    return ", ".join(f"{state} {count}" for state, count in summary.items())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", metavar="SEQUENCE", help="DICOM file, folder of DICOM files or images, or video file")
    parser.add_argument("--a", metavar="DIR", required=True, help="folder of annotator A's LabelMe files")
    parser.add_argument("--b", metavar="DIR", required=True, help="folder of annotator B's LabelMe files")
    parser.add_argument("--json", metavar="OUT", dest="json_out", required=True, help="write the decisions here (atomically)")
    parser.add_argument("--label", metavar="NAME", action="append", default=None,
                        help="LabelMe label that marks the tip (repeatable; default: tip)")
    add_threshold_arguments(parser)
    parser.add_argument("--pixel-spacing-mm", metavar="S", type=float, default=None,
                        help="pixel spacing in mm to use when the sequence carries no calibration")


def check_two_readers(a_dir: str, b_dir: str) -> None:
    """Double confirmation needs two readers: the same folder given twice would confirm every box."""
    from pathlib import Path

    from annotations.errors import BadInputError

    if Path(a_dir).exists() and Path(a_dir).resolve() == Path(b_dir).resolve():
        raise BadInputError("--a and --b are the same folder; double confirmation needs two readers", str(b_dir))


def print_problems(problems) -> None:
    from annotations.errors import printable

    for problem in problems:  # a file name may hold a newline or a terminal escape: shown escaped
        print(f"tiptrack: warning: {printable(problem.message)} ({printable(problem.file)})", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    thresholds = thresholds_from_arguments(args)
    labels = tuple(args.label or ("tip",))
    check_two_readers(args.a, args.b)
    files = read_case_files(args.sequence, args.a, args.b, labels=labels, pixel_spacing_mm=args.pixel_spacing_mm)
    print_problems(files.problems)
    facts = files.sequence
    comparisons = compare_sequence(
        facts.frames, files.readings_a, files.readings_b, thresholds,
        height=facts.height, width=facts.width, pixel_spacing_mm=facts.pixel_spacing_mm,
        frame_flags=problem_frame_flags(files.problems, facts.frames),
    )
    summary = summarize(comparisons)
    with writing(args.json_out, "the decisions"):
        write_json_atomic(args.json_out, {
            "frames": facts.frames,
            "pixel_spacing_mm": facts.pixel_spacing_mm,
            "thresholds": thresholds.to_dict(),
            "decisions": [comparison.to_dict() for comparison in comparisons],
            "problems": [problem.to_dict() for problem in files.problems],
            "summary": summary,
        })
    print(f"{facts.frames} frames: {state_counts(summary)}; {len(files.problems)} problem(s) -> {args.json_out}")
    return 0
