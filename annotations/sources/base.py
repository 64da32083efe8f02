"""What every frame source shares: index checks, a bounded frame cache, display mapping,
the ``info()`` summary and the context-manager protocol.

A source subclass decodes one stored frame in ``_decode(index)`` and chooses its display
mapping in ``_display_mapping()``; everything else lives here.
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from pathlib import Path
from typing import Iterator

import numpy as np

from annotations.sources.display import DisplayMapping


class FrameCache:
    """A least-recently-used cache holding at most ``limit`` decoded frames."""

    def __init__(self, limit: int):
        self.limit = max(0, int(limit))
        self._frames: OrderedDict[int, np.ndarray] = OrderedDict()

    def __len__(self) -> int:
        return len(self._frames)

    def get(self, index: int) -> np.ndarray | None:
        frame = self._frames.get(index)
        if frame is not None:
            self._frames.move_to_end(index)
        return frame

    def put(self, index: int, frame: np.ndarray) -> None:
        if self.limit == 0:
            return
        frame.flags.writeable = False
        self._frames[index] = frame
        self._frames.move_to_end(index)
        while len(self._frames) > self.limit:
            self._frames.popitem(last=False)

    def clear(self) -> None:
        self._frames.clear()


class Sequence:
    """An ordered run of 2-D frames, decoded lazily.

    ``raw_frame(i)`` is the frame as stored (grey values, original dtype);
    ``frame(i)`` is the uint8 display image (windowed, MONOCHROME1 inverted) that
    trackers and the review UI work on. Both return arrays the caller may modify.
    """

    kind: str = ""

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        frames: int,
        height: int,
        width: int,
        bits_stored: int = 8,
        modality: str | None = None,
        pixel_spacing_mm: float | None = None,
        spacing_source: str | None = None,
        frame_time_ms: float | None = None,
        frame_names: list[str] | None = None,
        cache_frames: int = 64,
    ):
        self.path = Path(path)
        self.height = int(height)
        self.width = int(width)
        self.bits_stored = int(bits_stored)
        self.modality = modality
        self.pixel_spacing_mm = pixel_spacing_mm
        self.spacing_source = spacing_source
        self.frame_time_ms = frame_time_ms
        self.frame_names = frame_names
        self._frames = int(frames)
        self._cache = FrameCache(cache_frames)
        self._lock = threading.RLock()
        self._display: DisplayMapping | None = None
        self._closed = False

    # -- what a source provides -------------------------------------------------
    def _decode(self, index: int) -> np.ndarray:
        """The stored 2-D frame ``index`` (already range-checked)."""
        raise NotImplementedError

    def _display_mapping(self) -> DisplayMapping:
        return DisplayMapping()

    def frame_key(self, index: int) -> str:
        raise NotImplementedError

    def header(self):
        """The DICOM header of the first file without pixel data, or None."""
        return None

    def _release(self) -> None:
        """Close files or captures the source holds open."""

    # -- shared behaviour --------------------------------------------------------
    def __len__(self) -> int:
        return self._frames

    def __iter__(self) -> Iterator[np.ndarray]:
        for index in range(len(self)):
            yield self.frame(index)

    def __getitem__(self, index: int) -> np.ndarray:
        return self.frame(index)

    def __enter__(self) -> "Sequence":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.kind} {self.path} {len(self)}x{self.height}x{self.width}>"

    @property
    def cache_limit(self) -> int:
        return self._cache.limit

    @property
    def cached_frames(self) -> int:
        """How many decoded frames the cache holds now (never more than ``cache_limit``)."""
        return len(self._cache)

    def check_index(self, index: int) -> int:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"frame index must be an integer, not {type(index).__name__}")
        index = int(index)
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} is out of range: {self.path} has {len(self)} frames (0..{len(self) - 1})")
        return index

    def _stored(self, index: int) -> np.ndarray:
        index = self.check_index(index)
        with self._lock:
            frame = self._cache.get(index)
            if frame is None:
                frame = self._decode(index)
                self._cache.put(index, frame)
            return frame

    def raw_frame(self, index: int) -> np.ndarray:
        return self._stored(index).copy()

    def frame(self, index: int) -> np.ndarray:
        stored = self._stored(index)
        return self.display_mapping.apply(stored)

    @property
    def display_mapping(self) -> DisplayMapping:
        with self._lock:
            if self._display is None:
                self._display = self._display_mapping()
            return self._display

    def info(self) -> dict:
        """The summary of ``tiptrack info`` (see cli-contract.md)."""
        return {
            "frames": len(self),
            "height": self.height,
            "width": self.width,
            "bits_stored": self.bits_stored,
            "modality": self.modality,
            "pixel_spacing_mm": None if self.pixel_spacing_mm is None else round(float(self.pixel_spacing_mm), 6),
            "spacing_source": self.spacing_source,
            "frame_time_ms": None if self.frame_time_ms is None else round(float(self.frame_time_ms), 3),
        }

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._cache.clear()
                self._release()


def sample_indices(frames: int, count: int = 5) -> list[int]:
    """Up to ``count`` frame indices spread evenly over the run (for percentile windows)."""
    if frames <= count:
        return list(range(frames))
    return sorted({round(k * (frames - 1) / (count - 1)) for k in range(count)})
