"""Where streamed frames come from: a replayed SEQUENCE or a live camera.

A source yields ``CapturedFrame``s. ``live`` sources run on their own clock (a camera, or
a file replayed at ``--fps``): the publisher reads them through a ``LatestFrameSlot`` in a
capture thread, so that when tracking is slower than the source the newest frame wins
and the ones overwritten are counted as dropped. A file replayed as fast as possible is
not live: the tracker pulls each frame in turn and nothing is dropped.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from annotations.errors import BadInputError


@dataclass(frozen=True)
class CapturedFrame:
    index: int
    t_capture: float  # wall-clock time (s) at which the source made the frame available
    image: np.ndarray  # (H, W) uint8, display-mapped
    decode_ms: float  # reading and decoding the frame after capture


class SequenceSource:
    """Frames of a SEQUENCE, replayed at ``fps`` or as fast as the consumer pulls them."""

    def __init__(
        self,
        path: str,
        fps: float | None = None,
        start_frame: int = 0,
        preprocess: Callable[[np.ndarray], np.ndarray] | None = None,
    ):
        from annotations.sequence import open_sequence

        if fps is not None and not fps > 0:
            raise BadInputError(f"--fps must be positive, got {fps}", "--fps")
        self.sequence = open_sequence(path)
        if not 0 <= start_frame < len(self.sequence):
            raise BadInputError(f"start frame {start_frame} is outside 0..{len(self.sequence) - 1}", path)
        self.fps = fps
        self.start_frame = start_frame
        self.preprocess = preprocess
        self.live = fps is not None

    def __iter__(self) -> Iterator[CapturedFrame]:
        period = 1.0 / self.fps if self.fps else 0.0
        t0 = time.time()
        for k, index in enumerate(range(self.start_frame, len(self.sequence))):
            if period:
                due = t0 + k * period
                delay = due - time.time()
                if delay > 0:
                    time.sleep(delay)
            t_capture = time.time()
            image = self.sequence.frame(index)
            if self.preprocess is not None:
                image = self.preprocess(image)
            yield CapturedFrame(index, t_capture, image, (time.time() - t_capture) * 1000.0)

    def close(self) -> None:
        self.sequence.close()


class CameraSource:
    """``camera:N`` through OpenCV; ``preprocess`` maps the camera image to tracker input."""

    live = True

    def __init__(self, device: int, preprocess: Callable[[np.ndarray], np.ndarray] | None = None):
        import cv2

        # OpenCV logs every backend it tried to stderr; the contract allows one error line there.
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        try:
            self.capture = cv2.VideoCapture(device)
        finally:
            cv2.utils.logging.setLogLevel(level)
        if not self.capture.isOpened():
            raise BadInputError(f"camera {device} could not be opened", f"camera:{device}")
        self.device = device
        self.preprocess = preprocess
        self._cv2 = cv2

    def __iter__(self) -> Iterator[CapturedFrame]:
        index = 0
        while True:
            ok = self.capture.grab()
            t_capture = time.time()
            if not ok:
                return
            ok, image = self.capture.retrieve()
            if not ok:
                return
            if self.preprocess is not None:
                image = self.preprocess(image)
            elif image.ndim == 3:
                image = self._cv2.cvtColor(image, self._cv2.COLOR_BGR2GRAY)
            yield CapturedFrame(index, t_capture, image, (time.time() - t_capture) * 1000.0)
            index += 1

    def close(self) -> None:
        self.capture.release()


def open_source(spec: str, fps: float | None = None, rgb_preprocess: bool = False):
    """``camera:N`` or a SEQUENCE path; ``rgb_preprocess`` maps frames towards the X-ray look
    (meant for cameras, also useful on a recorded camera video)."""
    preprocess = None
    if rgb_preprocess:
        from tracker.preprocess import rgb_to_xray

        preprocess = rgb_to_xray
    if spec.startswith("camera:"):
        try:
            device = int(spec.split(":", 1)[1])
        except ValueError:
            raise BadInputError("a camera source is camera:N with N an integer", spec) from None
        return CameraSource(device, preprocess)
    return SequenceSource(spec, fps=fps, preprocess=preprocess)


class LatestFrameSlot:
    """A one-frame mailbox: a new frame replaces an unread one, which counts as dropped."""

    def __init__(self) -> None:
        self._frame: CapturedFrame | None = None
        self._closed = False
        self._condition = threading.Condition()
        self.dropped = 0

    def put(self, frame: CapturedFrame) -> None:
        with self._condition:
            if self._frame is not None:
                self.dropped += 1
            self._frame = frame
            self._condition.notify()

    def close(self) -> None:
        with self._condition:
            self._closed = True
            self._condition.notify_all()

    def take(self, timeout: float = 0.1) -> CapturedFrame | None:
        """The newest unread frame; None on timeout; raises EOFError once closed and empty."""
        with self._condition:
            if self._frame is None and not self._closed:
                self._condition.wait(timeout)
            frame, self._frame = self._frame, None
            if frame is None and self._closed:
                raise EOFError
            return frame
