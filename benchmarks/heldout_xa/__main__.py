"""``python -m benchmarks.heldout_xa OUT --runs N --seed S``: a held-out set of synthetic XA runs."""

from __future__ import annotations

import argparse
import sys
import time

from annotations.errors import TiptrackError
from benchmarks.heldout_xa.dataset import SIZES, generate_set
from benchmarks.heldout_xa.families import FAMILIES, Pins

DESCRIPTION = """\
Write N synthetic X-ray angiography runs with ground truth, from a rendering path that
training never sees, into OUT/run_000, OUT/run_001, ... (run.dcm + ground_truth.json, the
layout `tiptrack bench OUT` reads) and an index OUT/dataset.json. Every run draws one value
per family; --family NAME=VALUE pins one (NAME=V1,V2 draws among those). Families:
""" + "\n".join(f"  {name}: {', '.join(values)}" for name, values in FAMILIES.items())


def _at_least(minimum: int, name: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be at least {minimum}, got {value}")
        return value
    return parse


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.heldout_xa", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", metavar="OUT", help="folder to write the runs into (created if needed)")
    parser.add_argument("--runs", type=_at_least(1, "--runs"), default=6, help="number of runs (default 6)")
    parser.add_argument("--seed", type=_at_least(0, "--seed"), default=0, help="set seed (default 0)")
    parser.add_argument("--size", type=int, choices=SIZES, default=512, help="frame size in px (default 512)")
    parser.add_argument("--frames", type=_at_least(2, "--frames"), default=90, help="frames per run (default 90)")
    parser.add_argument("--family", action="append", metavar="NAME=VALUE", help="pin a family (repeatable)")
    args = parser.parse_args(argv)
    try:
        pins = Pins.parse(args.family)
        started = time.perf_counter()

        def progress(index: int, name: str, truth: dict, seconds: float) -> None:
            family = truth["family"]
            print(f"  {name}: {truth['target']}, {family['mode']}, contrast {family['contrast']}, "
                  f"{family['bits']}-bit, {sum(truth['visible'])}/{len(truth['visible'])} visible, "
                  f"{truth['motion_px_per_frame']['mean']:.1f} px/frame, {seconds:.1f} s", file=sys.stderr)

        index = generate_set(args.out, args.runs, args.seed, args.size, args.frames, pins, progress)
    except TiptrackError as exc:
        print(f"heldout_xa: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"heldout_xa: error: {exc.strerror or exc} ({exc.filename or args.out})", file=sys.stderr)
        return 2
    elapsed = time.perf_counter() - started
    print(f"{len(index['runs'])} run(s) of {args.frames} frames at {args.size} px in {args.out} "
          f"({elapsed:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
