"""tiptrack stream SOURCE --init X1,Y1,X2,Y2 --publish tcp://127.0.0.1:PORT"""

from __future__ import annotations

import json
import os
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
SIGINT and SIGTERM stop the stream cleanly and print a summary.

The control socket binds to loopback (tcp://127.0.0.1:<publish port + 1>) whatever
interface --publish uses. --control ADDRESS binds it elsewhere; off loopback every request
must then carry the shared secret ({"cmd": ..., "secret": ...}), read from the file given
with --control-secret-file or from $TIPTRACK_CONTROL_SECRET, else generated and printed.
set_box takes a box inside the frame of a tip's size; any other request is refused with an
answer, and the stream goes on."""


def add_arguments(parser) -> None:
    parser.add_argument("source", metavar="SOURCE", help="a SEQUENCE path, or camera:N for an OpenCV camera")
    parser.add_argument("--init", required=True, metavar="X1,Y1,X2,Y2", help="the tip's box in the first frame")
    parser.add_argument("--publish", required=True, metavar="ADDRESS", help="ZeroMQ PUB address, e.g. tcp://127.0.0.1:5555")
    parser.add_argument(
        "--control",
        metavar="ADDRESS",
        help="ZeroMQ REP address for control (default: tcp://127.0.0.1 on the publish port + 1; 'none' disables it); "
             "off loopback it requires a shared secret",
    )
    parser.add_argument("--control-secret-file", metavar="FILE",
                        help="file holding the control socket's shared secret (at least 16 characters; default: "
                             "$TIPTRACK_CONTROL_SECRET, else generated and printed when --control is off loopback)")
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


def control_secret(args, control: str | None) -> tuple[str | None, bool]:
    """The control socket's secret (None: none needed) and whether it was generated here."""
    from app.stream.control import SECRET_VARIABLE, checked_secret, control_needs_secret, generated_secret

    if args.control_secret_file:
        try:
            text = Path(args.control_secret_file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise BadInputError(f"cannot read the control secret: {getattr(exc, 'strerror', None) or exc}",
                                args.control_secret_file) from None
        return checked_secret(text, args.control_secret_file), False
    if os.environ.get(SECRET_VARIABLE):
        return checked_secret(os.environ[SECRET_VARIABLE], f"${SECRET_VARIABLE}"), False
    if control is not None and control_needs_secret(control):
        return generated_secret(), True
    return None, False


def run(args) -> int:
    from app.proposals import build_checked_tracker
    from app.stream.control import default_control_address, parse_address
    from app.stream.publisher import StreamPublisher
    from app.stream.sources import open_source

    try:
        box = parse_box_argument(args.init)
    except ValueError as exc:
        raise BadInputError(str(exc), "--init") from None
    if args.stats_json and Path(args.stats_json).is_dir():  # found before streaming, not after
        raise BadInputError("is a folder; give a file name", args.stats_json)
    parse_address(args.publish, "--publish")
    control = args.control if args.control is not None else default_control_address(args.publish)
    if control == "none":
        control = None
    if control is not None:
        parse_address(control, "--control")
    secret, generated = control_secret(args, control)
    tracker = build_checked_tracker(args.tracker, args.weights, args.device)
    source = open_source(args.source, fps=args.fps, rgb_preprocess=args.rgb_preprocess)
    sequence = getattr(source, "sequence", None)  # a file: its frame size is known before streaming
    if sequence is not None and box.clipped(sequence.width, sequence.height) is None:
        source.close()
        raise BadInputError(f"box {box.as_list()} lies outside the {sequence.width}x{sequence.height} frame", "--init")
    publisher = StreamPublisher(source, tracker, box, args.publish, control=control, lost_below=args.lost_below,
                                control_secret=secret)

    def on_signal(signum, frame) -> None:
        publisher.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(f"streaming {args.source} on {args.publish}" + (f", control on {control}" if control else ""), file=sys.stderr, flush=True)
    if generated:
        print(f"control secret (generated; every control request must carry it): {secret}", file=sys.stderr, flush=True)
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
