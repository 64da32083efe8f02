"""``tiptrack export WORKSPACE --format labelme|coco|yolo|got10k --out DIR`` (cli-contract.md)."""

from __future__ import annotations

import argparse
import os

from app.commands._output import writing
from exporters import FORMATS

NAME = "export"
HELP = "write the reconciled dataset as LabelMe, COCO, YOLO or GOT-10k, with splits and a manifest"
DESCRIPTION = """\
Write WORKSPACE's reconciled labels as a training dataset in DIR.

By default only trusted labels are exported: double-confirmed by both annotators,
adjudicated by a reviewer, or confirmed by a second reader. Other frames are left out
of the label files (GOT-10k keeps every frame of a sequence and gives them no box);
--include-unconfirmed adds them with their status. Every export also holds
splits.json (train/val/test by patient, seeded), decisions.csv (every frame's decision,
exported or not) and manifest.json (tool version, thresholds, counts, sha256 of every
file). The export is written to a temporary folder beside DIR and renamed into place,
so DIR is complete or absent; an existing non-empty DIR is refused unless --overwrite,
and --overwrite replaces only an earlier tiptrack export (a folder holding exactly the
files its manifest.json lists). DIR and the --zip file must not be, contain or lie inside
the workspace or any case's sequence or annotator folders.

--deidentify anonymizes with the DICOM PS3.15 Annex E basic profile (dicom-anonymizer),
replaces case names, frame keys and reviewer names by pseudonyms, writes no source path,
drops free text (reviewers' reasons; --keep-free-text scrubs the header's identifying
values from it instead), and checks the finished export for every identifying value of
the source headers before renaming it into place."""

PSEUDONYM_KEY_VARIABLE = "TIPTRACK_PSEUDONYM_KEY"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    parser.add_argument("--format", required=True, choices=sorted(FORMATS), help="export format")
    parser.add_argument("--out", metavar="DIR", required=True, help="export folder to create (must not exist or be empty)")
    parser.add_argument("--deidentify", action="store_true",
                        help="remove patient-identifying values from every file and file name (PS3.15 basic profile)")
    parser.add_argument("--include-unconfirmed", action="store_true",
                        help="also export frames without a trusted label, marked with their status")
    parser.add_argument("--split", metavar="TRAIN,VAL,TEST", default="0.7,0.15,0.15",
                        help="fractions of patients for train, val and test (default: 0.7,0.15,0.15)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the split (default: 0); same seed, same split")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing export in DIR (the old one stays until the new one is complete)")
    parser.add_argument("--pseudonym-key", metavar="KEY", default=None,
                        help=f"secret for --deidentify pseudonyms, to get the same ones across exports (never written "
                             f"out; default: ${PSEUDONYM_KEY_VARIABLE}, else random per export)")
    parser.add_argument("--keep-free-text", action="store_true",
                        help="with --deidentify: keep reviewers' reasons, scrubbed of the headers' identifying values "
                             "(default: drop them; a reason can name what no header holds)")
    parser.add_argument("--zip", metavar="FILE", default=None, help="also write the export as a zip file")


def run(args: argparse.Namespace) -> int:
    from annotations.errors import BadInputError
    from annotations.store import Workspace
    from exporters import ExportOptions, export
    from exporters.archive import write_zip
    from exporters.common import SPLITS, parse_split_argument, protected_paths
    from exporters.destination import check_destination

    options = ExportOptions(
        include_unconfirmed=args.include_unconfirmed,
        deidentify=args.deidentify,
        split_fractions=parse_split_argument(args.split),
        seed=args.seed,
        overwrite=args.overwrite,
        pseudonym_key=args.pseudonym_key or os.environ.get(PSEUDONYM_KEY_VARIABLE) or None,
        keep_free_text=args.keep_free_text,
    )
    if args.keep_free_text and not args.deidentify:
        raise BadInputError("--keep-free-text goes with --deidentify (without it, free text is exported as it is)",
                            "--keep-free-text")
    with Workspace.open(args.workspace) as workspace:
        cases = workspace.reconciled_cases()
    # Both destinations are checked before anything is written.
    protected = [("the workspace", args.workspace), *protected_paths(cases)]
    check_destination(args.out, protected, "--out")
    if args.zip:
        check_destination(args.zip, [*protected, ("the export folder", args.out)], "--zip")
    result = export(cases, args.out, args.format, options, protected=[("the workspace", args.workspace)])
    if args.zip:
        with writing(args.zip, "the zip file"):
            write_zip(result.path, args.zip)
    manifest = result.manifest
    splits = ", ".join(f"{s} {manifest['splits'][s]['cases']}" for s in SPLITS)
    exported = manifest["exported"]
    print(
        f"exported {len(cases)} case(s) as {args.format} ({splits}): {exported['box']} box(es), "
        f"{exported['absent']} confirmed absent, {exported['unconfirmed']} unconfirmed without box"
        f"{', de-identified (free text ' + manifest['options']['free_text'] + ')' if args.deidentify else ''} -> {result.path}"
    )
    return 0
