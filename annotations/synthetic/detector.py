"""From the chain's grey levels to the values a file stores and the 8-bit frames a reader shows.

The system's tone curve (plain log, a gamma, or a steep curve that clips at either end)
maps grey levels to [0, 1]; the detector stores them in 8, 10, 12 or 16 bits, using part
of its range; a VOI window fitted to the first frame (matched to the content, narrow so
both ends clip, or wide so the content keeps few grey levels) maps stored values to the
8-bit display, with the same code the DICOM reader uses (annotations.sources.display),
and JPEG export may follow. The stored values are what the writer puts in the DICOM
file, MONOCHROME2 or MONOCHROME1; the reader's mapping gives back the frames exactly,
dense-is-dark either way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from annotations.sources.display import LINEAR_EXACT, DisplayMapping, Window

_BITS = {"8bit": 8, "10bit": 10, "12bit": 12, "16bit": 16}
_MIN_CONTENT = 0.3  # tone below the median grey a window shows at least (a dense device's contrast)


@dataclass
class DisplayChain:
    tone: str  # "log", "gamma" or "saturated"
    gamma: float
    steepness: float  # slope of the saturated tone curve
    midpoint: float  # where the saturated curve puts the field's median grey (0..1)
    bits: int
    scale: float  # stored levels per unit of tone
    base: float  # stored level of tone 0
    window_kind: str  # "matched", "narrow" or "wide"
    window_factor: float  # window width over the content's width
    window_shift: float  # -1..1: where the field's median sits in the window (40 % to 85 % of it)
    polarity: str  # "monochrome2" or "monochrome1", as the file stores it
    jpeg_quality: int  # 0: no JPEG export
    anchor: float = 0.5  # the field's median grey over 255, found by ``fit`` (the saturated curve's pivot)
    window: Window | None = None  # in stored MONOCHROME2 values, fitted on the first frame
    _mapping: DisplayMapping | None = field(default=None, repr=False)

    @classmethod
    def random(cls, rng: np.random.Generator, families: dict[str, str]) -> "DisplayChain":
        u = rng.uniform(size=8)  # as many draws whatever the families
        bits = _BITS[families["detector"]]
        top = float(2 ** bits - 1)
        used = 1.0 if bits == 8 else 0.3 + 0.65 * u[0]  # wider detectors rarely fill their range
        kind = families["window"]
        factor = {"matched": 1.0 + 0.6 * u[1], "narrow": 0.45 + 0.35 * u[1], "wide": 2.2 + 2.8 * u[1]}[kind]
        return cls(
            tone=families["tone"], gamma=float(np.exp(np.log(0.5) + u[2] * np.log(1.8 / 0.5))),
            steepness=float(1.3 + 0.9 * u[3]), midpoint=float(0.35 + 0.3 * u[4]),
            bits=bits, scale=float(top * used), base=float(u[5] * top * (1.0 - used)),
            window_kind=kind, window_factor=float(factor), window_shift=float(2 * u[6] - 1),
            polarity=families["polarity"],
            jpeg_quality=int(round(50 + 45 * u[7])) if families["compression"] == "jpeg" else 0,
        )

    @property
    def top(self) -> int:
        return 2 ** self.bits - 1

    @property
    def stored_bits(self) -> int:
        """Bits of the values the file keeps: a JPEG export keeps the displayed 8 bits."""
        return 8 if self.jpeg_quality or self.bits == 8 else self.bits

    def tone_curve(self, grey: np.ndarray) -> np.ndarray:
        x = np.clip(np.asarray(grey, np.float32) * np.float32(1 / 255.0), 0.0, 1.0)
        if self.tone == "gamma":
            return np.power(x, np.float32(self.gamma))
        if self.tone == "saturated":
            pivot = np.float32(self.midpoint - self.anchor * self.steepness)
            return np.clip(x * np.float32(self.steepness) + pivot, 0.0, 1.0)
        return x

    def stored(self, grey: np.ndarray) -> np.ndarray:
        values = np.rint(self.tone_curve(grey) * np.float32(self.scale) + np.float32(self.base))
        return np.clip(values, 0, self.top).astype(np.uint8 if self.bits == 8 else np.uint16)

    def fit(self, grey: np.ndarray, inside: np.ndarray) -> None:
        """Fit the VOI window to a frame's content inside the field (noise-free grey levels)."""
        sample = grey[inside][::7]
        # The brightness control keeps the median mid-range: a steep curve clips the tails, not the field.
        self.anchor = float(np.clip(np.median(sample) / 255.0, 0.0, 1.0))
        tone = self.tone_curve(sample)
        low, middle, high = (float(v) for v in np.percentile(tone, [1.0, 50.0, 99.0]))
        # A flat subtracted background still has to show a device's full contrast below it.
        low, high = max(min(low, middle - _MIN_CONTENT), 0.0), min(max(high, middle + 0.1), 1.0)
        width = max((high - low) * self.window_factor, 2.0 / self.scale)
        # The field's median lands at 40-85 % of the window (dark runs and bright ones), but the
        # window never starts far below the unexposed level: outside the field stays dark.
        lowest = max(middle - (0.625 + 0.225 * self.window_shift) * width, -0.03 * width)
        centre = lowest + 0.5 * width
        centre, width = centre * self.scale + self.base, width * self.scale
        # Kept as a DICOM decimal string keeps it, so the file's reader maps exactly as here.
        self.window = Window(float(f"{centre:.2f}"), float(f"{width:.2f}"), LINEAR_EXACT)
        self._mapping = None

    def written_window(self) -> Window:
        """The window as the file carries it (MONOCHROME1 flips the stored values)."""
        if self.polarity == "monochrome1":
            return Window(float(f"{self.top - self.window.center:.2f}"), self.window.width, LINEAR_EXACT)
        return self.window

    def render(self, grey: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the values the file stores, the 8-bit frame its reader shows) for one frame."""
        stored = self.stored(grey)
        inverted = self.polarity == "monochrome1"
        if self._mapping is None:
            self._mapping = DisplayMapping(window=self.written_window(), invert=inverted)
        frame = self._mapping.apply(self.top - stored if inverted else stored)
        if self.jpeg_quality:
            ok, encoded = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            frame = cv2.imdecode(encoded, cv2.IMREAD_GRAYSCALE)
        if self.stored_bits == 8:
            return (255 - frame if inverted else frame), frame
        return (self.top - stored if inverted else stored), frame

    def curve(self, grey: np.ndarray) -> np.ndarray:
        """The displayed level of a grey level, before any rounding (for visibility)."""
        return self.window.apply(self.tone_curve(grey).astype(np.float64) * self.scale + self.base)

    def quantisation_noise(self) -> float:
        """Display levels of noise the rounding (and the JPEG export) add, as a standard deviation."""
        step = max(1.0, 255.0 / max(self.window.width, 1e-6))
        jpeg = 0.06 * (100 - self.jpeg_quality) if self.jpeg_quality else 0.0
        return float(np.hypot(step / np.sqrt(12.0), jpeg))
