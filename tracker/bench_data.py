"""Sequences with ground truth for the benchmark, read from the two layouts tiptrack writes.

- The synthetic generator's output (``tiptrack synth``)::

      DATA/case_000/run.dcm              the run (frames as every tracker sees them)
      DATA/case_000/ground_truth.json    {"boxes": [[x1, y1, x2, y2], ...], "visible": [...],
                                          "pixel_spacing_mm": 0.25, ...}

- The GOT-10k-style tracking export (``tiptrack export --format got10k``)::

      DATA/[split/]<seq>/00000001.png ...  frames
      DATA/[split/]<seq>/groundtruth.txt   "x,y,w,h" per frame; a zero size means no box
      DATA/[split/]<seq>/absence.label     1 where the tip is absent (optional)
      DATA/[split/]<seq>/meta_info.ini     "pixel_spacing_mm: 0.25" (optional)

DATA may also be one case or sequence folder itself.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from annotations.boxes import Box
from annotations.errors import BadInputError

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}
SYNTH_TRUTH = "ground_truth.json"
GOT10K_TRUTH = "groundtruth.txt"


@dataclass(frozen=True)
class BenchSequence:
    name: str
    frames: np.ndarray  # (N, H, W) uint8, display-mapped
    boxes: tuple[Box | None, ...]  # the true tip box where the tip is visible, else None
    pixel_spacing_mm: float | None

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def first_labelled(self) -> int | None:
        return next((i for i, box in enumerate(self.boxes) if box is not None), None)


def _natural_key(text: str) -> list:
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", text)]


def find_bench_folders(root: str | Path) -> list[Path]:
    """Every folder at or below ``root`` holding a synthetic or a GOT-10k ground truth."""
    root = Path(root)
    if not root.is_dir():
        raise BadInputError("no such folder", root)
    truths = list(root.rglob(SYNTH_TRUTH)) + list(root.rglob(GOT10K_TRUTH))
    folders = sorted({path.parent for path in truths}, key=lambda p: _natural_key(str(p.relative_to(root))))
    if not folders:
        raise BadInputError(f"no sequence with ground truth ({SYNTH_TRUTH} or {GOT10K_TRUTH}) found", root)
    return folders


def read_bench_sequence(folder: Path, name: str | None = None) -> BenchSequence:
    name = name or folder.name
    if (folder / SYNTH_TRUTH).is_file():
        return read_synthetic_case(folder, name)
    return read_got10k_sequence(folder, name)


def read_bench_data(root: str | Path) -> list[BenchSequence]:
    root = Path(root)
    folders = find_bench_folders(root)
    names = [str(f.relative_to(root)) if f != root else f.name for f in folders]
    return [read_bench_sequence(folder, name.replace("/", "_")) for folder, name in zip(folders, names)]


# --- the synthetic generator's cases -------------------------------------------------
def read_synthetic_case(folder: Path, name: str) -> BenchSequence:
    from annotations.sequence import open_sequence

    truth_path = folder / SYNTH_TRUTH
    try:
        truth = json.loads(truth_path.read_text(encoding="utf-8"))
        boxes = [Box.from_list(values) for values in truth["boxes"]]
        visible = [bool(v) for v in truth.get("visible", [True] * len(boxes))]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BadInputError(f"unreadable ground truth: {exc}", truth_path) from None
    run = folder / "run.dcm"
    source = run if run.is_file() else folder / "frames"
    with open_sequence(source) as sequence:
        if len(sequence) != len(boxes) or len(visible) != len(boxes):
            raise BadInputError(f"{len(boxes)} boxes for {len(sequence)} frames", truth_path)
        frames = np.stack([sequence.frame(i) for i in range(len(sequence))])
        spacing = truth.get("pixel_spacing_mm") or sequence.pixel_spacing_mm
    return BenchSequence(name, frames, tuple(b if v else None for b, v in zip(boxes, visible)),
                         float(spacing) if spacing else None)


# --- GOT-10k-style export ------------------------------------------------------------
def _box_from_line(line: str, where: str) -> Box | None:
    parts = [p for p in re.split(r"[,\s]+", line.strip()) if p]
    try:
        x, y, width, height = (float(p) for p in parts)
    except ValueError:
        raise BadInputError(f"expected x,y,w,h, got {line.strip()!r}", where) from None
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


def read_got10k_sequence(folder: Path, name: str) -> BenchSequence:
    truth_path = folder / GOT10K_TRUTH
    lines = [line for line in truth_path.read_text(encoding="utf-8").splitlines() if line.strip()]
    boxes = [_box_from_line(line, f"{truth_path}:{number}") for number, line in enumerate(lines, 1)]
    images = sorted((p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES),
                    key=lambda p: _natural_key(p.name))
    if len(images) != len(boxes):
        raise BadInputError(f"{len(boxes)} boxes for {len(images)} frames", truth_path)
    absence_path = folder / "absence.label"
    if absence_path.is_file():
        flags = [line.strip() for line in absence_path.read_text(encoding="utf-8").splitlines() if line.strip()]
        boxes = [None if flag == "1" else box for box, flag in zip(boxes, flags + ["0"] * len(boxes))]
    frames = []
    for image in images:
        pixels = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE)
        if pixels is None:
            raise BadInputError("cannot read image", image)
        frames.append(pixels)
    if len({f.shape for f in frames}) != 1:
        raise BadInputError("frames differ in size", folder)
    return BenchSequence(name, np.stack(frames), tuple(boxes), _spacing_from_meta(folder / "meta_info.ini"))
