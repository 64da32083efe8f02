"""The interface every tracker answers, the Siamese one and the baselines alike."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from annotations.boxes import Box


class Tracker(ABC):
    """Single-target tracker over 2-D uint8 frames (H, W), display-mapped.

    ``init`` is given the first frame and the target's box; each ``update`` returns
    the box in the next frame and a confidence in [0, 1].
    """

    name: str = "tracker"

    @abstractmethod
    def init(self, frame: np.ndarray, box: Box) -> None: ...

    @abstractmethod
    def update(self, frame: np.ndarray) -> tuple[Box, float]: ...

    @property
    def model_version(self) -> str:
        """What produced the boxes (stored with proposals): name plus weights digest where any."""
        return self.name


class TemplateMemory(ABC):
    """A tracker that can be shown more views of its target: the trusted frames of the same
    case, which ``tiptrack propose`` gives it after ``init``."""

    @abstractmethod
    def remember(self, frame: np.ndarray, box: Box) -> None: ...


# --- the working scale ------------------------------------------------------------------
WORKING_SIZE = 512  # px: the frame side the trackers' lengths are set for (a tip of ~12 px)


def working_scale(shape: tuple[int, ...], working_size: int | None = WORKING_SIZE) -> float:
    """Frame px per working px: a frame whose longer side exceeds ``working_size`` is
    tracked shrunk to it (a 1024 px run by half); a smaller one, or None, as it is."""
    longer = max(shape[:2])
    return longer / working_size if working_size and longer > working_size else 1.0


def shrink(frame: np.ndarray, scale: float) -> np.ndarray:
    """``frame`` at the working scale; box coordinates divide by ``scale`` (Box.scaled)."""
    if scale == 1.0:
        return frame
    import cv2

    height, width = frame.shape[:2]
    size = (max(1, round(width / scale)), max(1, round(height / scale)))
    return cv2.resize(frame, size, interpolation=cv2.INTER_AREA)


def clip_center(box: Box, shape: tuple[int, ...]) -> Box:
    """Keep the box's centre inside the frame (the size is kept)."""
    height, width = shape[:2]
    cx = min(max(box.center[0], 0.0), float(width))
    cy = min(max(box.center[1], 0.0), float(height))
    return Box.from_center(cx, cy, box.width, box.height)


class AtWorkingScale(Tracker):
    """Any tracker, given frames shrunk to the working scale and answering in the frame's
    own pixels, so that a baseline's search radius (set for 512 px frames) means at 1024 px
    what it means at 512. The Siamese tracker does the same itself (SearchPolicy.working_size)."""

    def __init__(self, inner: Tracker, working_size: int | None = WORKING_SIZE) -> None:
        self.inner = inner
        self.name = inner.name
        self.working_size = working_size
        self.scale = 1.0

    @property
    def model_version(self) -> str:
        return self.inner.model_version

    def init(self, frame: np.ndarray, box: Box) -> None:
        self.scale = working_scale(np.shape(frame), self.working_size)
        self.inner.init(shrink(frame, self.scale), box.scaled(1.0 / self.scale))

    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        box, confidence = self.inner.update(shrink(frame, self.scale))
        if self.scale == 1.0:
            return box, confidence  # the baseline's own answer, untouched
        return clip_center(box.scaled(self.scale), np.shape(frame)), confidence
