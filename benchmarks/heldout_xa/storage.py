"""From processed values to the integers a DICOM file stores, and the text burnt into them.

Eight-bit runs store the display itself (the window and gamma already applied, as most XA
exports do); deeper runs store a wider range of the processed values through the gamma curve
and name the display range in the header's VOI window (optionally behind a modality rescale
and with a sigmoid VOI function). MONOCHROME1 stores dense as high.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from benchmarks.heldout_xa.detector import Exposure


@dataclass(frozen=True)
class StoredMapping:
    bits: int
    photometric: str
    low: float  # processed value stored as 0 (deep runs) or shown black (8-bit)
    high: float
    gamma: float
    window_center: float  # in modality units (after the rescale)
    window_width: float
    rescale_slope: float
    rescale_intercept: float
    voi_function: str

    @property
    def maximum(self) -> int:
        return (1 << self.bits) - 1

    @classmethod
    def for_run(cls, rng: np.random.Generator, exposure: Exposure, bits: int, photometric: str) -> "StoredMapping":
        low, high = exposure.window
        gamma = exposure.detector.gamma
        if bits == 8:
            return cls(8, photometric, low, high, gamma, 127.5, 256.0, 1.0, 0.0, "LINEAR")
        span = high - low
        wide_low = low - rng.uniform(0.3, 1.0) * span
        wide_high = high + rng.uniform(0.3, 1.0) * span
        maximum = (1 << bits) - 1

        def stored(value: float) -> float:
            return maximum * ((value - wide_low) / (wide_high - wide_low)) ** gamma

        s_low, s_high = stored(low), stored(high)
        if photometric == "MONOCHROME1":
            s_low, s_high = maximum - s_high, maximum - s_low
        slope, intercept = 1.0, 0.0
        if rng.uniform() < 0.3:
            intercept = -float(1 << (bits - 1))
        function = "SIGMOID" if rng.uniform() < 0.2 else "LINEAR"
        width = s_high - s_low
        if function == "SIGMOID":
            width *= 0.8  # a sigmoid's width is its steepest part; this shows about the same range
        return cls(bits, photometric, wide_low, wide_high, gamma, 0.5 * (s_low + s_high) + intercept,
                   float(width), slope, intercept, function)

    def store(self, values: np.ndarray, exposure: Exposure, text: np.ndarray | None) -> np.ndarray:
        if self.bits == 8:
            shown = exposure.display(values)
            if text is not None:
                shown = np.maximum(shown, text)
            stored = np.rint(255.0 * shown)
            if self.photometric == "MONOCHROME1":
                stored = 255.0 - stored
            return stored.astype(np.uint8)
        unit = np.clip((values - self.low) * np.float32(1.0 / (self.high - self.low)), 0.0, 1.0).astype(np.float32)
        if self.gamma != 1.0:
            unit = cv2.pow(unit, self.gamma)
        stored = self.maximum * unit
        if text is not None:
            lit = (self.window_center - self.rescale_intercept + 0.5 * self.window_width)
            if self.photometric == "MONOCHROME1":
                lit = self.maximum - (self.window_center - self.rescale_intercept - 0.5 * self.window_width)
            stored = np.where(text > 0, np.maximum(stored, text * min(lit, self.maximum)), stored)
        if self.photometric == "MONOCHROME1":
            stored = self.maximum - stored
        return np.rint(np.clip(stored, 0, self.maximum)).astype(np.uint16)


@dataclass(frozen=True)
class BurntText:
    """Acquisition text in the corners, as angiography systems burn it into exported runs."""

    lines: tuple[tuple[str, tuple[float, float]], ...]  # (text, position as a share of the size)
    scale: float
    level: float  # grey level of the text, a share of white
    thickness: int

    @classmethod
    def random(cls, rng: np.random.Generator, size: int, primary: float, secondary: float, fps: str,
               frames: int) -> "BurntText":
        side = "LAO" if primary >= 0 else "RAO"
        tilt = "CRAN" if secondary >= 0 else "CAUD"
        corner = [(0.02, 0.05), (0.62, 0.05), (0.02, 0.97), (0.62, 0.97)]
        lines = [f"{side} {abs(primary):.0f}  {tilt} {abs(secondary):.0f}", f"{fps} F/S  {rng.integers(62, 95)} kV",
                 "HELD-OUT SYNTHETIC", "F {frame}/" + str(frames)]
        order = rng.permutation(4)
        return cls(tuple((lines[i], corner[k]) for k, i in enumerate(order)), float(rng.uniform(0.4, 0.6) * size / 512),
                   float(rng.uniform(0.75, 1.0)), 1 if size <= 512 else 2)

    def mask(self, size: int, frame: int) -> np.ndarray:
        canvas = np.zeros((size, size), np.uint8)
        for text, (x, y) in self.lines:
            cv2.putText(canvas, text.replace("{frame}", str(frame + 1)), (int(x * size), int(y * size)),
                        cv2.FONT_HERSHEY_SIMPLEX, self.scale, 255, self.thickness, cv2.LINE_AA)
        return canvas.astype(np.float32) / 255.0 * self.level
