"""Training sequences: generated on the fly by the synthetic generator, or read from a
GOT-10k-style export (the reconciliation's tracking export).

GOT-10k layout, read tolerantly: any folder below the given one that holds a
``groundtruth.txt`` is a sequence; its frames are the images in it (natural order;
``00000001.png``...); ``groundtruth.txt`` has one ``x,y,w,h`` line per frame (commas,
tabs or spaces; ``nan`` or a non-positive size means no box); ``absence.label`` (optional)
has 0/1 per frame, 1 meaning the target is absent; ``meta_info.ini`` is not needed.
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


@dataclass(frozen=True)
class TrackingSequence:
    name: str
    frames: np.ndarray  # (N, H, W) uint8
    boxes: tuple[Box | None, ...]  # None where the target is absent or unlabelled

    def __len__(self) -> int:
        return len(self.frames)

    def labelled(self) -> list[int]:
        return [i for i, box in enumerate(self.boxes) if box is not None]


def synthetic_sequences(count: int, frames: int, size: int, seed: int) -> list[TrackingSequence]:
    """``count`` cases of the synthetic generator, seeds ``seed .. seed + count - 1``."""
    from annotations.synthetic import generate_case

    sequences = []
    for index in range(count):
        case = generate_case(seed + index, frames=frames, size=size)
        boxes = tuple(box if visible else None for box, visible in zip(case.boxes, case.visible))
        sequences.append(TrackingSequence(f"synthetic_{seed + index}", np.asarray(case.frames, np.uint8), boxes))
    return sequences


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def _parse_box_line(line: str, where: str) -> Box | None:
    parts = [p for p in re.split(r"[,\s]+", line.strip()) if p]
    if len(parts) != 4:
        raise BadInputError(f"expected x,y,w,h, got {line.strip()!r}", where)
    try:
        x, y, w, h = (float(p) for p in parts)
    except ValueError:
        raise BadInputError(f"expected numbers x,y,w,h, got {line.strip()!r}", where) from None
    if not all(math.isfinite(v) for v in (x, y, w, h)) or w <= 0 or h <= 0:
        return None
    return Box.from_xywh(x, y, w, h)


def read_got10k_sequence(folder: Path) -> TrackingSequence:
    ground_truth = folder / "groundtruth.txt"
    lines = [line for line in ground_truth.read_text().splitlines() if line.strip()]
    images = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES), key=lambda p: _natural_key(p.name))
    if not images:
        raise BadInputError("no frames next to groundtruth.txt", str(folder))
    boxes = [_parse_box_line(line, f"{ground_truth}:{number}") for number, line in enumerate(lines, 1)]
    if len(boxes) not in (1, len(images)):
        raise BadInputError(f"{len(boxes)} boxes for {len(images)} frames", str(ground_truth))
    boxes += [None] * (len(images) - len(boxes))
    absence = folder / "absence.label"
    if absence.exists():
        flags = [line.strip() for line in absence.read_text().splitlines() if line.strip()]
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
    return TrackingSequence(folder.name, np.stack(frames), tuple(boxes))


def read_got10k(root: str | Path) -> list[TrackingSequence]:
    root = Path(root)
    if not root.is_dir():
        raise BadInputError("not a folder", str(root))
    folders = sorted({p.parent for p in root.rglob("groundtruth.txt")}, key=lambda p: _natural_key(str(p)))
    if not folders:
        raise BadInputError("no GOT-10k sequence (a folder with groundtruth.txt) found", str(root))
    return [read_got10k_sequence(folder) for folder in folders]


def split_by_sequence(sequences: list[TrackingSequence], fraction: float, seed: int
                      ) -> tuple[list[TrackingSequence], list[TrackingSequence]]:
    """(train, validation): whole sequences go to one side, chosen by a seeded permutation."""
    if len(sequences) < 2 or fraction <= 0:
        return list(sequences), []
    order = np.random.default_rng(seed).permutation(len(sequences))
    count = min(len(sequences) - 1, max(1, round(fraction * len(sequences))))
    validation = set(order[:count].tolist())
    return ([s for i, s in enumerate(sequences) if i not in validation],
            [s for i, s in enumerate(sequences) if i in validation])
