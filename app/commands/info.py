"""``tiptrack info SEQUENCE --json OUT``: what a run holds (cli-contract.md)."""

from __future__ import annotations

import argparse
import json

from annotations.atomic import write_json_atomic
from annotations.sequence import open_sequence
from app.commands._output import writing

NAME = "info"
HELP = "describe a sequence: frames, size, bits, modality, pixel spacing, frame time"
DESCRIPTION = """\
Open SEQUENCE (a DICOM file, a folder of single-frame DICOM files, a folder of
PNG/JPEG/TIFF/BMP frames or an mp4/avi/mov video) and write its summary as JSON:

  {"frames": 90, "height": 512, "width": 512, "bits_stored": 8, "modality": "XA",
   "pixel_spacing_mm": 0.25, "spacing_source": "ImagerPixelSpacing", "frame_time_ms": 66.7}

pixel_spacing_mm is ImagerPixelSpacing divided by EstimatedRadiographicMagnificationFactor
where both are present, else ImagerPixelSpacing, else PixelSpacing, else the value of
--pixel-spacing-mm, else null. The first and the last frame are decoded, so a file that
cannot be read fails here."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", metavar="SEQUENCE", help="DICOM file, folder of DICOM files or images, or video file")
    parser.add_argument(
        "--json", metavar="OUT", dest="json_out",
        help="write the summary to this JSON file (written atomically); without it the JSON goes to stdout",
    )
    parser.add_argument(
        "--pixel-spacing-mm", metavar="S", type=float, default=None,
        help="pixel spacing in mm to report when the source carries no calibration",
    )


def run(args: argparse.Namespace) -> int:
    with open_sequence(args.sequence, pixel_spacing_mm=args.pixel_spacing_mm) as sequence:
        sequence.frame(0)
        sequence.frame(len(sequence) - 1)
        summary = sequence.info()
        kind = sequence.kind
    if args.json_out:
        with writing(args.json_out, "the summary"):
            write_json_atomic(args.json_out, summary)
        spacing = "no pixel spacing" if summary["pixel_spacing_mm"] is None else (
            f"{summary['pixel_spacing_mm']} mm/px from {summary['spacing_source']}"
        )
        print(
            f"{args.sequence}: {kind}, {summary['frames']} frame(s) of {summary['width']}x{summary['height']}, "
            f"{summary['bits_stored']} bits, {spacing} -> {args.json_out}"
        )
    else:
        print(json.dumps(summary))
    return 0
