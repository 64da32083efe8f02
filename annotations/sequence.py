"""Open any X-ray run tiptrack accepts as one ``Sequence`` of 2-D frames.

A SEQUENCE (cli-contract.md) is a DICOM file (single- or multi-frame), a folder of
single-frame DICOM files (InstanceNumber order), a folder of PNG/JPEG/TIFF/BMP frames
(natural sort order) or a video file (mp4, avi, mov). Frames are decoded on demand and
at most ``cache_frames`` decoded frames are kept.

    with open_sequence("run.dcm") as sequence:
        image = sequence.frame(0)        # uint8, display-mapped
        print(sequence.info())
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from annotations.errors import BadInputError
from annotations.sources.base import Sequence
from annotations.sources.dicom import DicomFileSequence, DicomFolderSequence
from annotations.sources.images import IMAGE_EXTENSIONS, ImageFolderSequence
from annotations.sources.video import VIDEO_EXTENSIONS, VideoSequence

__all__ = ["Sequence", "open_sequence", "USER_SPACING", "DICOM_EXTENSIONS", "IMAGE_EXTENSIONS", "VIDEO_EXTENSIONS"]

USER_SPACING = "--pixel-spacing-mm"
DICOM_EXTENSIONS = (".dcm", ".dicom", ".dic")


def open_sequence(
    path: str | os.PathLike,
    pixel_spacing_mm: float | None = None,
    cache_frames: int = 64,
) -> Sequence:
    """Open ``path`` as a Sequence.

    ``pixel_spacing_mm`` is used only where the source itself has no calibration; the
    sequence's ``spacing_source`` then reads ``"--pixel-spacing-mm"``.
    Raises BadInputError (or UnsupportedEncodingError) naming the file and the problem.
    """
    user_spacing = _checked_spacing(pixel_spacing_mm)
    path = Path(path)
    if not path.exists():
        raise BadInputError("no such file or folder", path)
    sequence = _open_folder(path, cache_frames) if path.is_dir() else _open_file(path, cache_frames)
    if sequence.pixel_spacing_mm is None and user_spacing is not None:
        sequence.pixel_spacing_mm = user_spacing
        sequence.spacing_source = USER_SPACING
    return sequence


def _checked_spacing(value) -> float | None:
    if value is None:
        return None
    try:
        spacing = float(value)
    except (TypeError, ValueError):
        spacing = math.nan
    if not math.isfinite(spacing) or spacing <= 0:
        raise BadInputError(f"pixel spacing must be a positive number of mm, not {value!r}", USER_SPACING)
    return spacing


def _open_file(path: Path, cache_frames: int) -> Sequence:
    try:
        if path.stat().st_size == 0:
            raise BadInputError("file is empty", path)
    except OSError as exc:
        raise BadInputError(f"cannot read file: {exc.strerror or exc}", path) from None
    suffix = path.suffix.lower()
    if suffix in VIDEO_EXTENSIONS:
        return VideoSequence(path, cache_frames=cache_frames)
    if suffix in DICOM_EXTENSIONS or _has_dicom_marker(path):
        return DicomFileSequence(path, cache_frames=cache_frames)
    if suffix in IMAGE_EXTENSIONS:
        raise BadInputError("a single image is not a sequence: give the folder that holds the frames", path)
    raise BadInputError(
        f"unsupported file type {suffix or 'without extension'}: expected a DICOM file "
        f"({', '.join(DICOM_EXTENSIONS)}), a video ({', '.join(VIDEO_EXTENSIONS)}) or a folder of frames",
        path,
    )


def _open_folder(folder: Path, cache_frames: int) -> Sequence:
    try:
        entries = [entry for entry in folder.iterdir() if not entry.name.startswith(".")]
    except OSError as exc:
        raise BadInputError(f"cannot list folder: {exc.strerror or exc}", folder) from None
    files = [entry for entry in entries if entry.is_file()]
    if not entries:
        raise BadInputError("folder is empty", folder)
    images = [path for path in files if path.suffix.lower() in IMAGE_EXTENSIONS]
    dicoms = [path for path in files if _is_dicom_candidate(path)]
    if images and dicoms:
        raise BadInputError("folder holds both DICOM files and images: give a folder of one kind", folder)
    if dicoms:
        return DicomFolderSequence(folder, dicoms, cache_frames=cache_frames)
    if images:
        return ImageFolderSequence(folder, images, cache_frames=cache_frames)
    raise BadInputError(
        f"no DICOM or image files in the folder (looked for {', '.join(DICOM_EXTENSIONS + IMAGE_EXTENSIONS)} "
        "and DICOM files without extension)",
        folder,
    )


def _is_dicom_candidate(path: Path) -> bool:
    if path.name.upper() == "DICOMDIR":
        return False
    suffix = path.suffix.lower()
    return suffix in DICOM_EXTENSIONS or (suffix == "" and _has_dicom_marker(path))


def _has_dicom_marker(path: Path) -> bool:
    """The DICM marker after the 128-byte preamble of a DICOM Part 10 file."""
    try:
        with open(path, "rb") as handle:
            handle.seek(128)
            return handle.read(4) == b"DICM"
    except OSError:
        return False
