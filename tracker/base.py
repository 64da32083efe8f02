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
