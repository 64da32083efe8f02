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
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from annotations.boxes import Box
from annotations.errors import BadInputError
from tracker.got10k import GROUND_TRUTH as GOT10K_TRUTH
from tracker.got10k import natural_key, read_got10k_folder

SYNTH_TRUTH = "ground_truth.json"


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


def find_bench_folders(root: str | Path) -> list[Path]:
    """Every folder at or below ``root`` holding a synthetic or a GOT-10k ground truth."""
    root = Path(root)
    if not root.is_dir():
        raise BadInputError("no such folder", root)
    truths = list(root.rglob(SYNTH_TRUTH)) + list(root.rglob(GOT10K_TRUTH))
    folders = sorted({path.parent for path in truths}, key=lambda p: natural_key(str(p.relative_to(root))))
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
def read_got10k_sequence(folder: Path, name: str) -> BenchSequence:
    sequence = read_got10k_folder(folder)
    if sequence.labelled_lines != len(sequence.frames):
        raise BadInputError(f"{sequence.labelled_lines} boxes for {len(sequence.frames)} frames: the benchmark needs "
                            "one per frame", folder / GOT10K_TRUTH)
    return BenchSequence(name, sequence.frames, sequence.boxes, sequence.pixel_spacing_mm)
