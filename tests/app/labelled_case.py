"""A small case on disk for command-line tests: PNG frames and two annotators' LabelMe
files written with labelme's own ``LabelFile.save``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from labelme._label_file import LabelFile
from PIL import Image

from annotations.boxes import Box
from annotations.labelme_io import rectangle_shape

SIZE = 256
FRAMES = 6
BOX = Box.from_center(100, 100, 12)

# Frame 0 confirmed, 1 disagreement, 2 single A, 3 single B, 4 absent for both, 5 no files.
A_BOXES = {0: BOX, 1: BOX, 2: BOX, 4: None}
B_BOXES = {0: BOX.translated(1, 1), 1: BOX.translated(30, 0), 3: BOX, 4: None}


def save_labelme(folder: Path, frame: int, box: Box | None, *, height: int = SIZE, label: str = "tip") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"frame_{frame:04d}.json"
    shapes = [] if box is None else [rectangle_shape(box, label)]
    LabelFile().save(str(path), shapes, f"../frames/frame_{frame:04d}.png", height, SIZE)
    return path


def write_case(root: Path, a_boxes=None, b_boxes=None) -> dict[str, Path]:
    frames = root / "frames"
    frames.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for frame in range(FRAMES):
        image = rng.integers(0, 255, (SIZE, SIZE), dtype=np.uint8)
        Image.fromarray(image).save(frames / f"frame_{frame:04d}.png")
    for name, boxes in (("annotator_a", a_boxes or A_BOXES), ("annotator_b", b_boxes or B_BOXES)):
        for frame, box in boxes.items():
            save_labelme(root / name, frame, box)
    return {"sequence": frames, "a": root / "annotator_a", "b": root / "annotator_b"}
