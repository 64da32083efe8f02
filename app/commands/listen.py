"""tiptrack listen tcp://HOST:PORT"""

from __future__ import annotations

import signal
import sys

NAME = "listen"
HELP = "print the tip messages of a tiptrack stream"
DESCRIPTION = "Subscribe to a `tiptrack stream` and print each message as one JSON line. SIGINT/SIGTERM stop it cleanly."


def add_arguments(parser) -> None:
    parser.add_argument("address", metavar="ADDRESS", help="the stream's PUB address, e.g. tcp://127.0.0.1:5555")
    parser.add_argument("--count", type=int, help="stop after this many messages")
    parser.add_argument("--timeout", type=float, help="stop when no message came for this many seconds")
    parser.add_argument("--latest-only", action="store_true", help="keep only the newest message (for slow readers)")


def run(args) -> int:
    import zmq

    from annotations.errors import BadInputError
    from app.stream.subscriber import TipSubscriber

    stopping = False

    def on_signal(signum, frame) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    received = 0
    try:
        opened = TipSubscriber(args.address, latest_only=args.latest_only)
    except zmq.ZMQError as exc:
        raise BadInputError(f"cannot connect: {exc.strerror}", args.address) from None
    with opened as subscriber:
        waited = 0.0
        while not stopping and (args.count is None or received < args.count):
            got = subscriber.receive_raw(timeout_ms=100)
            if got is None:
                waited += 0.1
                if args.timeout is not None and waited >= args.timeout:
                    break
                continue
            waited = 0.0
            sys.stdout.write(got[0].decode("utf-8") + "\n")
            sys.stdout.flush()
            received += 1
    return 0
