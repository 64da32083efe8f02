"""A case as it lies on disk: one sequence and two annotators' LabelMe folders, read once.

Shared by ``tiptrack reconcile`` (which only compares) and the workspace import
(which stores); the files are only read, never modified.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from annotations.labelme_io import SIZE_MISMATCH, read_annotator_folder
from annotations.protocol import FLAG_IMAGE_SIZE_MISMATCH
from annotations.readings import Problem, Reading

_LAST_NUMBER = re.compile(r"(\d+)(?!.*\d)")


def problem_frame_flags(problems, frames: int) -> dict[int, tuple[str, ...]]:
    """Flags for frames whose file was rejected for a reason a reviewer should see.

    A LabelMe file drawn on an image of another size is not used (it is a Problem), so
    its frame shows ``image_size_mismatch``; the frame is taken from the last number in
    the file name (``annotator_b/frame_0031.json`` -> 31), as the files are named.
    """
    flags: dict[int, set[str]] = {}
    for problem in problems:
        if SIZE_MISMATCH not in problem.message:
            continue
        match = _LAST_NUMBER.search(Path(problem.file).stem)
        if match and 0 <= int(match.group(1)) < frames:
            flags.setdefault(int(match.group(1)), set()).add(FLAG_IMAGE_SIZE_MISMATCH)
    return {frame: tuple(sorted(values)) for frame, values in flags.items()}


@dataclass(frozen=True)
class SequenceFacts:
    """What the protocol and the store need to know of a sequence."""

    path: str
    frames: int
    height: int
    width: int
    pixel_spacing_mm: float | None = None
    spacing_source: str | None = None
    frame_time_ms: float | None = None
    frame_keys: tuple[str, ...] | None = None  # one per frame; default "frame_NNNN"


@dataclass
class CaseFiles:
    sequence: SequenceFacts
    a_dir: Path
    b_dir: Path
    readings_a: dict[int, Reading] = field(default_factory=dict)
    readings_b: dict[int, Reading] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)


def read_case_files(
    sequence_path: str | os.PathLike,
    a_dir: str | os.PathLike,
    b_dir: str | os.PathLike,
    *,
    labels: Sequence[str] = ("tip",),
    pixel_spacing_mm: float | None = None,
) -> CaseFiles:
    """Open the sequence (its header only) and read both annotator folders against it."""
    from annotations.sequence import open_sequence

    with open_sequence(sequence_path, pixel_spacing_mm=pixel_spacing_mm) as sequence:
        facts = SequenceFacts(
            path=str(Path(sequence_path).resolve()),
            frames=len(sequence),
            height=sequence.height,
            width=sequence.width,
            pixel_spacing_mm=sequence.pixel_spacing_mm,
            spacing_source=sequence.spacing_source,
            frame_time_ms=sequence.frame_time_ms,
            frame_keys=tuple(sequence.frame_key(i) for i in range(len(sequence))),
        )
        frame_names = sequence.frame_names
    folders = [
        read_annotator_folder(
            folder, frames=facts.frames, height=facts.height, width=facts.width, labels=tuple(labels), frame_names=frame_names
        )
        for folder in (a_dir, b_dir)
    ]
    return CaseFiles(
        sequence=facts,
        a_dir=Path(a_dir).resolve(),
        b_dir=Path(b_dir).resolve(),
        readings_a=folders[0].readings,
        readings_b=folders[1].readings,
        problems=list(folders[0].problems) + list(folders[1].problems),
    )
