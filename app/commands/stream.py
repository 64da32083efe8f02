"""tiptrack stream SOURCE --init X1,Y1,X2,Y2 --publish tcp://127.0.0.1:PORT"""

from __future__ import annotations

import json
import re
import signal
import sys
from pathlib import Path

from annotations.atomic import write_json_atomic
from annotations.boxes import parse_box_argument
from annotations.errors import BadInputError
from app.commands._output import writing

NAME = "stream"
HELP = "track a live or replayed source and publish the tip on a ZeroMQ PUB socket"
DESCRIPTION = """Track SOURCE (a SEQUENCE, or camera:N) and publish one JSON message per frame:
  {"frame", "t_capture", "t_publish", "box", "center", "confidence", "lost"}
When tracking is slower than the source, the newest frame wins and the dropped frames
are counted. A REQ/REP control socket takes {"cmd": "set_box", "box": [...]},
{"cmd": "pause"}, {"cmd": "resume"}, {"cmd": "status"} and {"cmd": "stop"}.
SIGINT and SIGTERM stop the stream cleanly and print a summary."""


def add_arguments(parser) -> None:
    parser.add_argument("source", metavar="SOURCE", help="a SEQUENCE path, or camera:N for an OpenCV camera")
    parser.add_argument("--init", required=True, metavar="X1,Y1,X2,Y2", help="the tip's box in the first frame")
    parser.add_argument("--publish", required=True, metavar="ADDRESS", help="ZeroMQ PUB address, e.g. tcp://127.0.0.1:5555")
    parser.add_argument(
        "--control",
        metavar="ADDRESS",
        help="ZeroMQ REP address for control (default: the publish port + 1; 'none' disables it)",
    )
    parser.add_argument("--fps", type=float, help="replay a file at this many frames per second (default: as fast as possible)")
    parser.add_argument("--rgb-preprocess", action="store_true", help="map camera images towards the look of X-ray")
    parser.add_argument("--tracker", default="siamese", help="tracker name (default siamese; see tiptrack track --help)")
    parser.add_argument("--weights", help="weights file for the siamese tracker (default: the shipped weights)")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where the network runs")
    parser.add_argument("--lost-below", type=float, default=0.25, help="confidence under which a frame is marked lost")
    parser.add_argument(
        "--wait-subscriber",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="wait up to this long for a first subscriber before streaming (ZeroMQ drops messages sent before one joins)",
    )
    parser.add_argument("--stats-json", metavar="FILE", help="write the timing summary here at the end")


def default_control_address(publish: str) -> str | None:
    match = re.fullmatch(r"(tcp://.+):(\d+)", publish)
    if not match:
        return None
    return f"{match.group(1)}:{int(match.group(2)) + 1}"


def run(args) -> int:
    from app.proposals import build_checked_tracker
    from app.stream.publisher import StreamPublisher
    from app.stream.sources import open_source

    try:
        box = parse_box_argument(args.init)
    except ValueError as exc:
        raise BadInputError(str(exc), "--init") from None
    if args.stats_json and Path(args.stats_json).is_dir():  # found before streaming, not after
        raise BadInputError("is a folder; give a file name", args.stats_json)
    control = args.control if args.control is not None else default_control_address(args.publish)
    if control == "none":
        control = None
    tracker = build_checked_tracker(args.tracker, args.weights, args.device)
    source = open_source(args.source, fps=args.fps, rgb_preprocess=args.rgb_preprocess)
    sequence = getattr(source, "sequence", None)  # a file: its frame size is known before streaming
    if sequence is not None and box.clipped(sequence.width, sequence.height) is None:
        source.close()
        raise BadInputError(f"box {box.as_list()} lies outside the {sequence.width}x{sequence.height} frame", "--init")
    publisher = StreamPublisher(source, tracker, box, args.publish, control=control, lost_below=args.lost_below)

    def on_signal(signum, frame) -> None:
        publisher.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f"streaming {args.source} on {args.publish}" + (f", control on {control}" if control else ""), file=sys.stderr, flush=True)
    if args.wait_subscriber > 0 and not publisher.wait_for_subscriber(args.wait_subscriber):
        print("no subscriber joined; streaming anyway", file=sys.stderr, flush=True)
    summary = publisher.run()
    print(json.dumps(summary), flush=True)
    if summary["frames_dropped"]:
        print(f"dropped {summary['frames_dropped']} frames (tracking slower than the source)", file=sys.stderr)
    if args.stats_json:
        with writing(args.stats_json, "the timing summary"):
            write_json_atomic(args.stats_json, summary)
    return 0
