"""``tiptrack track SEQUENCE --init X1,Y1,X2,Y2 --json OUT`` (cli-contract.md)."""

from __future__ import annotations

import argparse

from annotations.atomic import write_json_atomic
from annotations.boxes import Box, parse_box_argument
from annotations.errors import BadInputError
from annotations.sequence import open_sequence
from app.commands._output import writing
from app.proposals import build_checked_tracker
from tracker.builder import TRACKER_NAMES
from tracker.loop import track_frames

NAME = "track"
HELP = "track the tip from a box in one frame through the rest of a sequence"
DESCRIPTION = f"""\
Initialise a tracker on the box --init in frame --start-frame of SEQUENCE and track the
tip through every later frame. The JSON written to OUT:

  {{"tracker": "siamese", "fps": 140.2,
   "frames": [{{"frame": 1, "box": [101.0, 81.5, 113.0, 93.5], "confidence": 0.93, "latency_ms": 6.1}}]}}

One entry for every frame after the start frame, in order; confidence is in [0, 1];
fps counts the tracking loop only (all frames are decoded before it starts).
Trackers: {", ".join(TRACKER_NAMES)}."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sequence", metavar="SEQUENCE", help="DICOM file, folder of DICOM files or images, or video file")
    parser.add_argument("--init", required=True, metavar="X1,Y1,X2,Y2",
                        help="the tip's box in the start frame, pixel corners (x right, y down)")
    parser.add_argument("--json", required=True, metavar="OUT", dest="json_out",
                        help="where to write the track (JSON, written atomically)")
    parser.add_argument("--start-frame", type=int, default=0, metavar="K",
                        help="0-based frame that --init is drawn on (default 0)")
    parser.add_argument("--tracker", default="siamese", metavar="NAME",
                        help=f"which tracker: {', '.join(TRACKER_NAMES)} (default siamese)")
    parser.add_argument("--weights", metavar="FILE",
                        help="network weights for the siamese tracker (default: the weights shipped with tiptrack)")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where the network runs (default cpu)")


def checked_init_box(text: str, width: int, height: int) -> Box:
    """The --init box, which must lie at least partly in the frame."""
    try:
        box = parse_box_argument(text)
    except ValueError as exc:
        raise BadInputError(str(exc), "--init") from None
    if box.clipped(width, height) is None:
        raise BadInputError(f"box {box.as_list()} lies outside the {width}x{height} frame", "--init")
    return box


def run(args: argparse.Namespace) -> int:
    tracker = build_checked_tracker(args.tracker, args.weights, args.device)
    with open_sequence(args.sequence) as sequence:
        count = len(sequence)
        if not 0 <= args.start_frame < count:
            raise BadInputError(f"start frame {args.start_frame} is not in 0..{count - 1}", "--start-frame")
        box = checked_init_box(args.init, sequence.width, sequence.height)
        indices = list(range(args.start_frame, count))
        frames = [sequence.frame(index) for index in indices]
    result = track_frames(tracker, frames, box, indices)
    track = {
        "tracker": args.tracker,
        "fps": round(result.fps, 1),
        "frames": [
            {"frame": item.frame, "box": item.box.as_list(2), "confidence": round(item.confidence, 4),
             "latency_ms": round(item.latency_ms, 3)}
            for item in result.frames
        ],
    }
    with writing(args.json_out, "the track"):
        write_json_atomic(args.json_out, track)
    print(f"{args.sequence}: tracked {len(result.frames)} frame(s) after frame {args.start_frame} with "
          f"{args.tracker} at {result.fps:.1f} fps -> {args.json_out}")
    return 0
