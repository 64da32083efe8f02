"""A folder of image files (PNG, JPEG, TIFF, BMP), one frame each, in natural sort order
(``frame_2`` before ``frame_10``). Colour images are converted to grey.

Image files carry no calibration. A ``dicominfo.txt`` beside the frames (the header dump
MATLAB's ``dicominfo`` prints, which DICOM-to-JPEG exports often keep) is read for
ImagerPixelSpacing, EstimatedRadiographicMagnificationFactor, PixelSpacing and frame time.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
from natsort import natsorted
from PIL import Image
from pydicom.dataset import Dataset

from annotations.errors import BadInputError
from annotations.sources import dicom_tags
from annotations.sources.base import Sequence, sample_indices
from annotations.sources.display import DisplayMapping, percentile_window

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
SIDECAR = "dicominfo.txt"
_DEEP_MODES = {"I", "I;16", "I;16B", "I;16L", "I;16N", "F"}
# What PIL raises for a file that is not a usable image; a header claiming an enormous
# size is refused (DecompressionBombError) before any pixel is decoded.
_UNREADABLE = (OSError, ValueError, SyntaxError, Image.DecompressionBombError)
_SIDECAR_KEYWORDS = (
    "ImagerPixelSpacing",
    "EstimatedRadiographicMagnificationFactor",
    "PixelSpacing",
    "FrameTime",
    "CineRate",
    "RecommendedDisplayFrameRate",
)


class ImageFolderSequence(Sequence):
    kind = "images"

    def __init__(self, folder: str | os.PathLike, files: list[Path], cache_frames: int = 64):
        folder = Path(folder)
        self._files = natsorted(files, key=lambda path: path.name)
        size, deep = None, None
        for path in self._files:
            this_size, this_deep = _probe(path)
            if size is None:
                size, deep, first = this_size, this_deep, path
            elif this_size != size:
                raise BadInputError(
                    f"frame size {this_size[1]}x{this_size[0]} differs from {size[1]}x{size[0]} of {first.name}", path
                )
            elif this_deep != deep:
                raise BadInputError(f"bit depth differs from {first.name}", path)
        sidecar = read_sidecar(folder / SIDECAR)
        spacing, source = dicom_tags.pixel_spacing(sidecar)
        super().__init__(
            folder,
            frames=len(self._files),
            height=size[1],
            width=size[0],
            bits_stored=16 if deep else 8,
            pixel_spacing_mm=spacing,
            spacing_source=source,
            frame_time_ms=dicom_tags.frame_time_ms(sidecar),
            frame_names=[path.name for path in self._files],
            cache_frames=cache_frames,
        )

    @property
    def files(self) -> list[Path]:
        return list(self._files)

    def _decode(self, index: int) -> np.ndarray:
        path = self._files[index]
        try:
            with Image.open(path) as image:
                if image.mode in _DEEP_MODES:
                    return np.clip(np.asarray(image), 0, 65535).astype(np.uint16)
                return np.asarray(image if image.mode == "L" else image.convert("L"))
        except _UNREADABLE as exc:
            raise BadInputError(f"cannot decode image: {' '.join(str(exc).split())}", path) from exc

    def _display_mapping(self) -> DisplayMapping:
        if self.bits_stored <= 8:
            return DisplayMapping()
        samples = [self._stored(index) for index in sample_indices(len(self))]
        return DisplayMapping(window=percentile_window(samples))

    def frame_key(self, index: int) -> str:
        return self._files[self.check_index(index)].name


def _probe(path: Path) -> tuple[tuple[int, int], bool]:
    """(width, height) and whether the image has more than 8 bits, from the header only."""
    try:
        with Image.open(path) as image:
            return image.size, image.mode in _DEEP_MODES
    except _UNREADABLE as exc:
        raise BadInputError(f"cannot read image: {' '.join(str(exc).split())}", path) from None


def read_sidecar(path: Path) -> Dataset:
    """The calibration values of a MATLAB ``dicominfo`` dump as a Dataset (empty if none)."""
    dataset = Dataset()
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return dataset
    for line in text.splitlines():
        keyword, _, value = line.strip().partition(":")
        if keyword not in _SIDECAR_KEYWORDS:
            continue
        # "[2x1 double]  =  [ 0.3080, 0.3080]" or "1.4014"
        value = value.split("=")[-1]
        numbers = re.findall(r"[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?", value)
        if not numbers:
            continue
        try:
            setattr(dataset, keyword, numbers if len(numbers) > 1 else numbers[0])
        except (ValueError, TypeError, OverflowError):
            continue
    return dataset
