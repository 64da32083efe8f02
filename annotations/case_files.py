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

from annotations.labelme_io import SIZE_MISMATCH, AnnotatorFolder, read_annotator_folder
from annotations.protocol import FLAG_COPIED_READING, FLAG_IMAGE_SIZE_MISMATCH
from annotations.readings import Problem, Reading

_LAST_NUMBER = re.compile(r"(\d{1,9})(?!.*\d)")
# In the Problem of a file that is the other annotator's; stored problems are matched by it.
NOT_A_SECOND_READING = "not a second reading"


def problem_frame_flags(problems, frames: int) -> dict[int, tuple[str, ...]]:
    """Flags for frames whose file was rejected for a reason a reviewer should see.

    A LabelMe file drawn on an image of another size is not used (it is a Problem), so
    its frame shows ``image_size_mismatch``; a file that is a copy of the other annotator's
    shows ``copied_reading``. The frame is the problem's own where it has one, else the
    last number in the file name (``annotator_b/frame_0031.json`` -> 31), as the files are named.
    """
    flags: dict[int, set[str]] = {}
    for problem in problems:
        if SIZE_MISMATCH in problem.message:
            flag = FLAG_IMAGE_SIZE_MISMATCH
        elif NOT_A_SECOND_READING in problem.message:
            flag = FLAG_COPIED_READING
        else:
            continue
        frame = problem.frame
        if frame is None:
            match = _LAST_NUMBER.search(Path(problem.file).stem)
            frame = int(match.group(1)) if match else None
        if frame is not None and 0 <= frame < frames:
            flags.setdefault(frame, set()).add(flag)
    return {frame: tuple(sorted(values)) for frame, values in flags.items()}


def drop_copied_readings(folder_a: AnnotatorFolder, folder_b: AnnotatorFolder) -> list[Problem]:
    """Take out of B every reading that is A's own file or a byte-identical copy of it.

    Two readers are two people: a file reached from both folders (a symlink, a hard link)
    or copied byte for byte is one reading, whichever folder it was copied from. Two
    independent "no tip here" files can be byte-identical (the same labelme writes the same
    empty file), so a copy counts only when the file holds a tip; the same file always does.
    Returns one Problem per dropped file; its frame is then flagged ``copied_reading``.
    """
    problems = []
    for frame, reading_b in sorted(folder_b.readings.items()):
        reading_a = folder_a.readings.get(frame)
        if reading_a is None:
            continue
        identity = folder_a.file_ids.get(frame)
        if identity is not None and identity == folder_b.file_ids.get(frame):
            why = f"the same file as {reading_a.file} (a link)"
        elif reading_a.checksum == reading_b.checksum and reading_a.boxes:
            why = f"a byte-identical copy of {reading_a.file}"
        else:
            continue
        del folder_b.readings[frame]
        problems.append(Problem(reading_b.file, f"{why}: one reading, {NOT_A_SECOND_READING}", frame=frame))
    return problems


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
    copies = drop_copied_readings(*folders)
    return CaseFiles(
        sequence=facts,
        a_dir=Path(a_dir).resolve(),
        b_dir=Path(b_dir).resolve(),
        readings_a=folders[0].readings,
        readings_b=folders[1].readings,
        problems=list(folders[0].problems) + list(folders[1].problems) + copies,
    )
