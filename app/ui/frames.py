"""Frames ready to send: display-mapped, windowed and JPEG-encoded, cached and encoded ahead.

One ``FrameSource`` per open case, shared by every browser looking at it. The
encoded JPEG is what the image plane receives, so stepping to a frame that was
encoded ahead costs a dictionary look-up. A background thread keeps the frames
just ahead of the most recent request encoded (newest request wins), which is
what keeps a 1024x1024 run smooth.
"""

from __future__ import annotations

import threading
from collections import OrderedDict

import cv2
import numpy as np

JPEG_QUALITY = 90
FULL_WINDOW = (255.0, 127.5)  # window, level: the identity mapping of a uint8 frame


def window_level_lut(window: float, level: float) -> np.ndarray:
    """uint8 -> uint8 look-up table for a window (width) and level (centre)."""
    window = max(float(window), 1.0)
    low = float(level) - window / 2.0
    values = (np.arange(256, dtype=np.float32) - low) * (255.0 / window)
    return np.clip(np.round(values), 0, 255).astype(np.uint8)


def encode_jpeg(image: np.ndarray, quality: int = JPEG_QUALITY) -> bytes:
    """JPEG bytes of a grayscale (H, W) or RGB (H, W, 3) uint8 image."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 array
        raise RuntimeError("JPEG encoding failed")
    return data.tobytes()


class _LRU:
    def __init__(self, capacity: int):
        self.capacity = capacity
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key):
        with self._lock:
            value = self._items.get(key)
            if value is not None:
                self._items.move_to_end(key)
            return value

    def put(self, key, value) -> None:
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.capacity:
                self._items.popitem(last=False)

    def __contains__(self, key) -> bool:
        with self._lock:
            return key in self._items


class FrameSource:
    """Display frames and their encodings for one sequence (anything with ``len`` and ``frame(i)``)."""

    def __init__(self, sequence, *, cache_frames: int = 96, ahead: int = 12, behind: int = 3):
        self.sequence = sequence
        self.frames = len(sequence)
        self.ahead = ahead
        self.behind = behind
        self._read_lock = threading.Lock()  # sequence readers are not guaranteed thread-safe
        self._display = _LRU(cache_frames)
        self._jpeg = _LRU(cache_frames * 2)
        self._wanted: tuple[int, int, float, float] | None = None
        self._wake = threading.Condition()
        self._closed = False
        self._worker = threading.Thread(target=self._encode_ahead, name="frame-prefetch", daemon=True)
        self._worker.start()

    # --- frames -------------------------------------------------------------------
    def display(self, index: int) -> np.ndarray:
        """The display-mapped (H, W) uint8 frame."""
        frame = self._display.get(index)
        if frame is None:
            with self._read_lock:
                frame = np.ascontiguousarray(self.sequence.frame(index), dtype=np.uint8)
            self._display.put(index, frame)
        return frame

    def read_all(self) -> list[np.ndarray]:
        """Every display frame, read straight from the sequence (for a tracker run; not cached)."""
        frames = []
        for index in range(self.frames):
            cached = self._display.get(index)
            if cached is None:
                with self._read_lock:
                    cached = np.ascontiguousarray(self.sequence.frame(index), dtype=np.uint8)
            frames.append(cached)
        return frames

    def windowed(self, index: int, window: float, level: float) -> np.ndarray:
        frame = self.display(index)
        if (window, level) == FULL_WINDOW:
            return frame
        return cv2.LUT(frame, window_level_lut(window, level))

    def jpeg(self, index: int, window: float, level: float) -> bytes:
        """JPEG of the windowed frame; encoded now unless it was encoded ahead."""
        key = (index, round(window, 1), round(level, 1))
        data = self._jpeg.get(key)
        if data is None:
            data = encode_jpeg(self.windowed(index, window, level))
            self._jpeg.put(key, data)
        return data

    def is_ready(self, index: int, window: float, level: float) -> bool:
        return (index, round(window, 1), round(level, 1)) in self._jpeg

    # --- encoding ahead -----------------------------------------------------------
    def prefetch(self, index: int, direction: int, window: float, level: float) -> None:
        """Ask the background thread to encode the frames around ``index`` in ``direction``."""
        with self._wake:
            self._wanted = (index, 1 if direction >= 0 else -1, window, level)
            self._wake.notify()

    def _encode_ahead(self) -> None:
        while True:
            with self._wake:
                while self._wanted is None and not self._closed:
                    self._wake.wait()
                if self._closed:
                    return
                index, direction, window, level = self._wanted
                self._wanted = None
            order = [index + direction * step for step in range(1, self.ahead + 1)]
            order += [index - direction * step for step in range(1, self.behind + 1)]
            for target in order:
                if self._closed or self._wanted is not None:
                    break  # a newer request wins
                if 0 <= target < self.frames and not self.is_ready(target, window, level):
                    try:
                        self.jpeg(target, window, level)
                    except Exception:  # a broken frame is reported when it is shown, not here
                        break

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify()
