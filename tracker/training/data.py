"""Training sequences: generated on the fly by the synthetic generator, or read from a
GOT-10k-style export (the reconciliation's tracking export).

Any folder below the given one that holds a ``groundtruth.txt`` is a sequence, read by
``tracker.got10k`` (the layout is described there).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from annotations.boxes import Box
from annotations.errors import BadInputError
from tracker.got10k import natural_key, read_got10k_folder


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


def read_got10k_sequence(folder: Path) -> TrackingSequence:
    sequence = read_got10k_folder(folder)
    return TrackingSequence(folder.name, sequence.frames, sequence.boxes)


def read_got10k(root: str | Path) -> list[TrackingSequence]:
    root = Path(root)
    if not root.is_dir():
        raise BadInputError("not a folder", str(root))
    folders = sorted({p.parent for p in root.rglob("groundtruth.txt")}, key=lambda p: natural_key(str(p)))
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
