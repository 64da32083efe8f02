"""``tiptrack import WORKSPACE --sequence SEQUENCE --a DIR --b DIR [--case NAME]`` (cli-contract.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from annotations.case_files import read_case_files
from annotations.store import Workspace
from app.commands.reconcile import (
    THRESHOLD_OPTIONS,
    add_threshold_arguments,
    check_two_readers,
    print_problems,
    state_counts,
    thresholds_from_arguments,
)

NAME = "import"
HELP = "add a case (sequence + two annotators' LabelMe folders) to a workspace and reconcile it"
DESCRIPTION = """\
Add a case to WORKSPACE (created if needed) and reconcile it with the double-confirmation
protocol. Importing the same case again is harmless: unchanged files change nothing,
changed annotator files update the readings, and every review decision is kept; a
decision whose readings changed underneath it is flagged needs_rereview. The source
files are only read, never modified. Threshold options apply to a new case, or replace
a re-imported case's thresholds when given. Readings drawn in the browser stay while the
folder has no file for their frame (or only the file they were drawn over); a file that is
new or changed since replaces them, and each such frame is named."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    parser.add_argument("--sequence", metavar="SEQUENCE", required=True,
                        help="DICOM file, folder of DICOM files or images, or video file")
    parser.add_argument("--a", metavar="DIR", required=True, help="folder of annotator A's LabelMe files")
    parser.add_argument("--b", metavar="DIR", required=True, help="folder of annotator B's LabelMe files")
    parser.add_argument("--case", metavar="NAME", default=None,
                        help="case name (default: the sequence's file name without extension)")
    parser.add_argument("--label", metavar="NAME", action="append", default=None,
                        help="LabelMe label that marks the tip (repeatable; default: tip)")
    parser.add_argument("--annotator-a", metavar="PERSON", default=None,
                        help="who annotator A is (default: the folder name); a second reader must be someone else")
    parser.add_argument("--annotator-b", metavar="PERSON", default=None, help="who annotator B is (default: the folder name)")
    add_threshold_arguments(parser)
    parser.add_argument("--pixel-spacing-mm", metavar="S", type=float, default=None,
                        help="pixel spacing in mm to use when the sequence carries no calibration")


def _default_case_name(sequence: str) -> str:
    path = Path(sequence).resolve()
    return path.stem if path.is_file() else path.name


def run(args: argparse.Namespace) -> int:
    # No threshold option keeps a re-imported case's thresholds.
    given = any(getattr(args, key) is not None for key in THRESHOLD_OPTIONS)
    thresholds = thresholds_from_arguments(args) if given else None
    name = args.case or _default_case_name(args.sequence)
    labels = tuple(args.label or ("tip",))
    # Read the files first: bad input leaves no half-made workspace behind.
    check_two_readers(args.a, args.b)
    files = read_case_files(args.sequence, args.a, args.b, labels=labels, pixel_spacing_mm=args.pixel_spacing_mm)
    with Workspace.open(args.workspace, create=True) as workspace:
        result = workspace.import_files(
            name, files, thresholds=thresholds, labels=labels, annotator_a=args.annotator_a, annotator_b=args.annotator_b,
        )
    print_problems(result.problems)
    for frame, side in result.browser_replaced:
        print(f"tiptrack: note: frame {frame}: {side.replace('_', ' ')}'s file, new or changed, replaces the reading "
              "made in the browser (kept in the history)", file=sys.stderr)
    if result.created:
        what = f"added case {name!r}"
    elif result.changed:
        what = (f"updated case {name!r}: {result.readings_updated} reading(s) changed, {result.readings_added} added, "
                f"{result.readings_removed} removed; {len(result.needs_rereview)} decision(s) need re-review")
    else:
        what = f"case {name!r} is up to date (nothing changed)"
    print(f"{what}; {result.frames} frames: {state_counts(result.summary)}; {len(result.problems)} problem(s) -> {args.workspace}")
    return 0
