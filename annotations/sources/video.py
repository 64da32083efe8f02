"""A video file (mp4, avi, mov) read through OpenCV, converted to grey.

Container frame counts are often estimates, so the count is checked by reading the
last frame, and counted frame by frame when that fails. Sequential reads (the common
case: tracking, playback) never seek; a random access seeks the capture.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import cv2
import numpy as np

from annotations.errors import BadInputError
from annotations.sources.base import Sequence

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov")

# FFmpeg prints its own complaints ("moov atom not found") on stderr, which would break
# the one-line error of the command line; OpenCV reads this on first use of FFmpeg.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")


class VideoSequence(Sequence):
    kind = "video"

    def __init__(self, path: str | os.PathLike, cache_frames: int = 64):
        path = Path(path)
        capture = cv2.VideoCapture(str(path))
        if not capture.isOpened():
            raise BadInputError("cannot open video (OpenCV found no decoder for it)", path)
        self._capture = capture
        self._next_index = 0
        try:
            ok, first = capture.read()
            if not ok or first is None:
                raise BadInputError("video has no readable frames", path)
            self._next_index = 1
            frames = self._count_frames()
            fps = capture.get(cv2.CAP_PROP_FPS)
            super().__init__(
                path,
                frames=frames,
                height=first.shape[0],
                width=first.shape[1],
                bits_stored=8,
                frame_time_ms=1000.0 / fps if math.isfinite(fps) and fps > 0 else None,
                cache_frames=cache_frames,
            )
            self._cache.put(0, _to_grey(first))
        except BaseException:
            capture.release()
            raise

    def _count_frames(self) -> int:
        capture = self._capture
        claimed = int(capture.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        if claimed > 0 and self._seek_read(claimed - 1) is not None and not capture.grab():
            self._next_index = -1
            return claimed
        capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
        count = 0
        while capture.grab():
            count += 1
        self._next_index = -1
        return count

    def _seek_read(self, index: int) -> np.ndarray | None:
        if index != self._next_index:
            self._capture.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, image = self._capture.read()
        self._next_index = index + 1 if ok else -1
        return image if ok else None

    def _decode(self, index: int) -> np.ndarray:
        image = self._seek_read(index)
        if image is None:
            raise BadInputError(f"cannot decode frame {index}", self.path)
        return _to_grey(image)

    def frame_key(self, index: int) -> str:
        return f"{self.path.name}:{self.check_index(index)}"

    def _release(self) -> None:
        self._capture.release()


def _to_grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
    return cv2.cvtColor(image, code)
