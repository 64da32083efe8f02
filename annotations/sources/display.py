"""Mapping stored pixel values to the 8-bit grey levels that trackers and the UI see.

DICOM order: modality LUT (RescaleSlope / RescaleIntercept), then the VOI window,
then MONOCHROME1 inversion. Data stored in 8 bits or fewer passes through unchanged
(apart from inversion): such runs were already windowed by the modality.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np

LINEAR = "LINEAR"
LINEAR_EXACT = "LINEAR_EXACT"
SIGMOID = "SIGMOID"
VOI_FUNCTIONS = (LINEAR, LINEAR_EXACT, SIGMOID)


@dataclass(frozen=True)
class Window:
    """A VOI window in rescaled (modality) units, as DICOM PS3.3 C.11.2.1.2 defines it."""

    center: float
    width: float
    function: str = LINEAR

    def apply(self, values: np.ndarray) -> np.ndarray:
        """Map float values to [0, 255] floats."""
        center, width = self.center, self.width
        if self.function == SIGMOID:
            return 255.0 / (1.0 + np.exp(-4.0 * (values - center) / width))
        if self.function == LINEAR_EXACT:
            scaled = (values - center) / width + 0.5
        else:
            scaled = (values - (center - 0.5)) / (width - 1.0) + 0.5
        return np.clip(scaled, 0.0, 1.0) * 255.0


def percentile_window(samples: Iterable[np.ndarray], low: float = 0.5, high: float = 99.5) -> Window:
    """A robust window over sampled (already rescaled) frames: the low..high percentile range."""
    values = np.concatenate([np.asarray(sample, dtype=np.float64).ravel() for sample in samples])
    lowest, highest = np.percentile(values, [low, high])
    width = float(highest - lowest)
    if not math.isfinite(width) or width <= 0:
        width = 1.0
    return Window(center=float(lowest) + width / 2.0, width=width, function=LINEAR_EXACT)


class DisplayMapping:
    """Stored values -> uint8, through a lookup table for 8- and 16-bit integer data."""

    def __init__(
        self,
        *,
        window: Window | None = None,
        slope: float = 1.0,
        intercept: float = 0.0,
        invert: bool = False,
    ):
        self.window = window
        self.slope = float(slope)
        self.intercept = float(intercept)
        self.invert = bool(invert)
        self._tables: dict[np.dtype, np.ndarray] = {}

    @property
    def passthrough(self) -> bool:
        return self.window is None

    def apply(self, raw: np.ndarray) -> np.ndarray:
        if raw.dtype.kind in "ui" and raw.dtype.itemsize <= 2:
            table = self._tables.get(raw.dtype)
            if table is None:
                table = self._tables[raw.dtype] = self._table(raw.dtype)
            offset = -np.iinfo(raw.dtype).min
            index = raw.astype(np.int32) + offset if offset else raw
            return table[index]
        return self._map(raw.astype(np.float64))

    def _table(self, dtype: np.dtype) -> np.ndarray:
        info = np.iinfo(dtype)
        return self._map(np.arange(info.min, info.max + 1, dtype=np.float64))

    def _map(self, values: np.ndarray) -> np.ndarray:
        if self.window is None:
            grey = np.clip(values, 0.0, 255.0)
        else:
            grey = self.window.apply(values * self.slope + self.intercept)
        if self.invert:
            grey = 255.0 - grey
        return np.rint(grey).astype(np.uint8)
