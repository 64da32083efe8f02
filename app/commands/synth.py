"""``tiptrack synth OUT --cases N --frames M --seed S [--family NAME=VALUE]``: a synthetic dataset."""

from __future__ import annotations

import argparse
import sys
import time

from annotations.errors import BadInputError
from app.commands._output import writing

NAME = "synth"
HELP = "write synthetic coronary runs with ground-truth device ends and two simulated annotators"
DESCRIPTION = """\
Generate N synthetic coronary X-ray runs into OUT/case_000, OUT/case_001, ... and an index
OUT/dataset.json. Each case holds:

  run.dcm              multi-frame XA DICOM (calibrated, made-up patient identifiers), stored as
                       the run's detector stores it: 8 bits, or 10-16 bits with a VOI window,
                       MONOCHROME2 or MONOCHROME1
  frames/frame_0000.png ...   the frames a LabelMe user works on
  annotator_a/, annotator_b/  LabelMe files of two simulated readers (jitter, misses, gross errors)
  ground_truth.json    the true target boxes, their visibility, look-alikes, families, and
                       every annotator event

Each run draws one value per family (annotations/synthetic/families.py): the target device
end (a guidewire's coil tip, a guiding catheter's end, a balloon or stent marker, a
microcatheter's tip), contrast, clutter, field, detector bits, VOI window, tone curve,
dose, lag, JPEG, frame rate, motion, table pan and DICOM polarity. --family pins a family
(target=balloon_marker), restricts it (frame_rate=7.5,30) or excludes values
(target!=wire_tip), to hold whole families out of a training set; small datasets take
the looks and the targets in turn. Each case is written into a temporary folder and
renamed when complete; the same --seed and --family give the same dataset."""

LOOK_CHOICES = ("dsa", "fluoro", "mixed")


def _positive(kind: type, name: str, minimum: int):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be at least {minimum}, got {value}")
        return value
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", metavar="OUT", help="folder to write the cases into (created if needed)")
    parser.add_argument("--cases", type=_positive(int, "--cases", 1), default=4,
                        help="number of cases to generate (default 4)")
    parser.add_argument("--frames", type=_positive(int, "--frames", 2), default=90,
                        help="frames per case (default 90)")
    parser.add_argument("--seed", type=_positive(int, "--seed", 0), default=0,
                        help="dataset seed; per-case seeds are derived from it (default 0)")
    parser.add_argument("--size", type=_positive(int, "--size", 64), default=512,
                        help="frame width and height in pixels, a multiple of 8 (default 512)")
    parser.add_argument("--look", choices=LOOK_CHOICES, default="mixed",
                        help="dsa (subtracted), fluoro (unsubtracted) or mixed, alternating (default)")
    parser.add_argument("--family", action="append", default=[], metavar="NAME=VALUE[,VALUE]",
                        help="pin or restrict a family (target=balloon_marker), or exclude values with "
                             "NAME!=VALUE[,VALUE]; repeat for several families")


def run(args: argparse.Namespace) -> int:
    from annotations.synthetic import generate_dataset
    from annotations.synthetic.families import check_choices, merge_choices, parse_family_choice

    if args.size % 8:
        raise BadInputError(f"--size must be a multiple of 8, got {args.size}", "command line")
    try:
        families = merge_choices([parse_family_choice(text) for text in args.family])
        if args.look != "mixed" and families.get("look", args.look) != args.look:
            raise ValueError(f"--look {args.look} contradicts --family look={families['look']}")
        check_choices(families)
    except ValueError as exc:
        raise BadInputError(f"--family: {exc}", "command line") from None
    started = time.perf_counter()

    def progress(index: int, case_dir, case) -> None:
        visible = sum(case.visible)
        print(f"[{index + 1}/{args.cases}] {case_dir}: {case.target}, {case.look}, {len(case.frames)} frames, "
              f"{case.pixel_spacing_mm:.3f} mm/px, target visible in {visible}/{len(case.frames)} frames "
              f"({time.perf_counter() - started:.1f} s)", flush=True)

    with writing(str(args.out), "the dataset"):
        generate_dataset(args.out, cases=args.cases, frames=args.frames, seed=args.seed, size=args.size,
                         look=args.look, progress=progress, families=families)
    print(f"{args.cases} cases -> {args.out}/dataset.json", file=sys.stdout)
    return 0
