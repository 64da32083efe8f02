"""The one reader of a GOT-10k-style sequence folder (the reconciliation's tracking export),
for training and for the benchmark alike.

Read tolerantly: the frames are the images in the folder (natural order; ``00000001.png``...);
``groundtruth.txt`` has one ``x,y,w,h`` line per frame, or only the first frame's (commas,
tabs or spaces; ``nan`` or a non-positive size means no box); ``absence.label`` (optional)
has 0/1 per frame, 1 meaning the target is absent; ``meta_info.ini`` (optional) may give
``pixel_spacing_mm``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from annotations.boxes import Box
from annotations.errors import BadInputError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
GROUND_TRUTH = "groundtruth.txt"


@dataclass(frozen=True)
class Got10kSequence:
    frames: np.ndarray  # (N, H, W) uint8
    boxes: tuple[Box | None, ...]  # one per frame; None where absent or unlabelled
    labelled_lines: int  # how many frames groundtruth.txt covers (N, or 1 for a first-frame-only file)
    pixel_spacing_mm: float | None


def natural_key(text: str) -> list:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", text)]


def parse_box_line(line: str, where: str) -> Box | None:
    parts = [p for p in re.split(r"[,\s]+", line.strip()) if p]
    if len(parts) != 4:
        raise BadInputError(f"expected x,y,w,h, got {line.strip()!r}", where)
    try:
        x, y, width, height = (float(p) for p in parts)
    except ValueError:
        raise BadInputError(f"expected numbers x,y,w,h, got {line.strip()!r}", where) from None
    if not all(math.isfinite(v) for v in (x, y, width, height)) or width <= 0 or height <= 0:
        return None
    return Box.from_xywh(x, y, width, height)


def _spacing_from_meta(path: Path) -> float | None:
    if not path.is_file():
        return None
    for line in path.read_text(encoding="utf-8", errors="replace").splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "pixel_spacing_mm":
            try:
                spacing = float(value.strip())
            except ValueError:
                return None
            return spacing if math.isfinite(spacing) and spacing > 0 else None
    return None


def read_got10k_folder(folder: Path) -> Got10kSequence:
    ground_truth = folder / GROUND_TRUTH
    lines = [line for line in ground_truth.read_text(encoding="utf-8").splitlines() if line.strip()]
    images = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=lambda p: natural_key(p.name))
    if not images:
        raise BadInputError(f"no frames next to {GROUND_TRUTH}", str(folder))
    boxes = [parse_box_line(line, f"{ground_truth}:{number}") for number, line in enumerate(lines, 1)]
    if len(boxes) not in (1, len(images)):
        raise BadInputError(f"{len(boxes)} boxes for {len(images)} frames", str(ground_truth))
    labelled_lines = len(boxes)
    boxes += [None] * (len(images) - len(boxes))
    absence = folder / "absence.label"
    if absence.exists():
        flags = [line.strip() for line in absence.read_text(encoding="utf-8").splitlines() if line.strip()]
        for index, flag in enumerate(flags[: len(boxes)]):
            if flag not in ("0", "1"):
                raise BadInputError(f"expected 0 or 1, got {flag!r} on line {index + 1}", str(absence))
            if flag == "1":
                boxes[index] = None
    frames = []
    for image in images:
        pixels = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
        if pixels is None:
            raise BadInputError("cannot read image", str(image))
        frames.append(pixels)
    if len({f.shape for f in frames}) != 1:
        raise BadInputError("frames differ in size", str(folder))
    return Got10kSequence(np.stack(frames), tuple(boxes), labelled_lines, _spacing_from_meta(folder / "meta_info.ini"))
