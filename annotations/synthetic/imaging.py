"""From attenuation to the grey levels of the imaging chain, before its display mapping.

Fluoroscopy: counts = dose x exp(-attenuation) x vignette, Poisson noise (Gaussian
approximation, exact enough above ~20 counts) plus the detector's electronic noise,
then the log mapping of a real XA chain to grey levels (dense = dark). Subtracted
(DSA/roadmap): the anatomy mask is subtracted in the log domain, so what remains is
contrast, devices, the misregistration of anything that moved since the mask, and
amplified noise on a flat grey. System blur acts on the signal before the noise; a
lighter blur after it gives the noise the two-pixel grain the real runs show. A
recursive temporal filter (``Lag``) averages frames, which lowers the noise and leaves
ghosts behind moving devices. The grey levels are floats in 8-bit units; detector.py
turns them into stored and displayed values.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

# Photons per pixel behind zero attenuation, per dose family (fluoroscopy; cine DSA doubles them).
_COUNTS = {"low": (120.0, 450.0), "normal": (450.0, 2000.0), "high": (2000.0, 8000.0)}


@dataclass(frozen=True)
class Exposure:
    look: str
    counts: float  # photons per pixel behind zero attenuation at normal dose
    low_dose_frames: frozenset[int]
    low_dose_factor: float
    system_blur: float
    grain_blur: float
    gain: float  # grey levels per unit attenuation
    sharpen: float  # unsharp-mask amount of the system's edge enhancement
    offset: float  # grey level of zero attenuation (fluoro) or of the flat background (DSA)
    # (fluoroscopy: the median grey level until with_brightness turns it into an offset)
    electronic_noise: float = 0.0  # detector read noise, in counts
    lag: float = 0.0  # weight of the previous output in the recursive filter (0: none)

    @classmethod
    def random(cls, rng: np.random.Generator, look: str, frames: int, size: int, dose: str = "normal",
               lag: str = "none") -> "Exposure":
        scale = size / 512.0
        low = set()
        for _ in range(int(rng.integers(0, 3))):  # a few bursts of under-exposed frames
            start, length = int(rng.integers(0, frames)), int(rng.integers(1, 4))
            low.update(range(start, min(frames, start + length)))
        # As many draws whatever the families, so pinning one leaves the others' values alone.
        u = rng.uniform(size=9)
        lowest, highest = _COUNTS[dose]
        counts = float(np.exp(np.log(lowest) + u[0] * np.log(highest / lowest)))
        if look == "dsa":
            gain, offset = 50 + 80 * u[1], 90 + 90 * u[2]
        else:
            # Fluoroscopy offsets are set by the automatic brightness control (see with_brightness).
            gain, offset = 60 + 90 * u[1], 25 + 145 * u[2]
        return cls(
            look=look, counts=counts * (1.0 if look == "fluoro" else 2.0),
            low_dose_frames=frozenset(low), low_dose_factor=float(0.015 + 0.045 * u[3]),
            system_blur=float((0.6 + 0.6 * u[4]) * scale), grain_blur=float(0.4 + 0.5 * u[5]),
            gain=float(gain), offset=float(offset),
            sharpen=float(0.2 + 0.4 * u[6] if look == "dsa" else 0.3 + 1.2 * u[6]),
            electronic_noise=float(0.5 + 7.5 * u[7]),
            lag=float(0.25 + 0.4 * u[8]) if lag == "recursive" else 0.0,
        )

    def with_brightness(self, median_attenuation: float) -> "Exposure":
        """Automatic brightness control: the field's median lands on the drawn grey level."""
        if self.look == "dsa":
            return self
        return replace(self, offset=self.offset + self.gain * median_attenuation)

    def dose(self, frame: int) -> float:
        return self.counts * (self.low_dose_factor if frame in self.low_dose_frames else 1.0)

    def noise_grey_levels(self, frame: int, attenuation: float) -> float:
        """Standard deviation of the grey level at a pixel of this attenuation."""
        counts = self.dose(frame) * np.exp(-attenuation)
        sigma = self.gain * np.sqrt(max(counts, 1e-3) + self.electronic_noise ** 2) / max(counts, 1e-3)
        # The grain blur averages roughly (2 * sqrt(pi) * sigma)^2 pixels of white noise; the
        # recursive filter keeps (1 - a) / (1 + a) of the variance.
        averaged = sigma / max(1.0, 2 * np.sqrt(np.pi) * self.grain_blur)
        return float(averaged * np.sqrt((1.0 - self.lag) / (1.0 + self.lag)))


class Chain:
    """The imaging chain of one run: its exposure over its field, with what every frame shares kept."""

    def __init__(self, exposure: Exposure, vignette: np.ndarray, field: np.ndarray):
        self.exposure, self.vignette, self.field = exposure, vignette, field
        self.vignette_shift = (exposure.gain * 0.25 * np.log(vignette)).astype(np.float32)
        self._exposed: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def _photons(self, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """Photons per pixel behind nothing, and their log, at this frame's dose."""
        dose = self.exposure.dose(frame)
        if dose not in self._exposed:
            exposed = (dose * self.vignette).astype(np.float32)
            self._exposed[dose] = (exposed, np.log(exposed))
        return self._exposed[dose]

    def expose(self, rng: np.random.Generator, frame: int, attenuation: np.ndarray,
               mask_attenuation: np.ndarray | None, probes: np.ndarray | None = None,
               noise: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """One frame's grey levels (float, 8-bit units, dense = dark) from the total attenuation (and,
        for DSA, the mask's); also the noise-free grey level at each of ``probes`` ((P, 2) x, y).
        ``noise=False`` gives the frame as it would be without noise (what a window is fitted on)."""
        exposure = self.exposure
        signal = cv2.GaussianBlur(attenuation, (0, 0), exposure.system_blur)
        if noise:
            # In place where it can be: a 512 px frame is a quarter of a million floats per pass.
            exposed, log_exposed = self._photons(frame)
            counts = np.exp(-signal)
            counts *= exposed
            np.maximum(counts, np.float32(1e-3), out=counts)
            spread = counts + np.float32(exposure.electronic_noise ** 2)
            np.sqrt(spread, out=spread)
            log_image = rng.standard_normal(counts.shape, dtype=np.float32)
            log_image *= spread
            log_image += counts
            # A detector's offset keeps a reading above its read noise: no pixel logs as -inf.
            np.maximum(log_image, np.float32(1.0 + exposure.electronic_noise), out=log_image)
            np.log(log_image, out=log_image)
            log_image -= log_exposed  # = -attenuation + noise
        else:
            log_image = -signal
        expected = signal  # (negated where it is read)
        if exposure.look == "dsa":
            # The mask was averaged over many frames: its noise is negligible, the live frame's is not.
            mask = cv2.GaussianBlur(mask_attenuation, (0, 0), exposure.system_blur)
            log_image += mask
            expected = signal - mask
        grey = log_image
        grey *= np.float32(exposure.gain)
        grey += np.float32(exposure.offset)
        if exposure.look != "dsa":
            grey += self.vignette_shift
        darker = 0.0
        if frame in exposure.low_dose_frames:
            # The brightness control lags a dropped pulse: the frame is darker as well as noisier.
            darker = float(0.1 * exposure.gain * np.log(exposure.low_dose_factor))
            grey = grey + np.float32(darker)
        grey = cv2.GaussianBlur(grey, (0, 0), exposure.grain_blur)
        # Angiography systems enhance edges; it is what gives real frames their crisp mottle. Their
        # low-pass (sigma 10 px at 512 px) is smooth enough to take at a quarter of the size.
        size = grey.shape[0]
        small = cv2.resize(grey, (size // 4, size // 4), interpolation=cv2.INTER_AREA)
        low = cv2.resize(cv2.GaussianBlur(small, (0, 0), 2.5 * size / 512.0), (size, size),
                         interpolation=cv2.INTER_LINEAR)
        np.subtract(grey, low, out=low)
        low *= np.float32(exposure.sharpen)
        grey += low
        grey *= self.field
        if probes is None or not len(probes):
            return grey, np.zeros(0, np.float32)
        cols = np.clip(np.round(probes[:, 0]).astype(int), 0, size - 1)
        rows = np.clip(np.round(probes[:, 1]).astype(int), 0, size - 1)
        clean = exposure.offset - exposure.gain * expected[rows, cols] + darker
        if exposure.look != "dsa":
            clean = clean + self.vignette_shift[rows, cols]
        return grey, (clean * self.field[rows, cols]).astype(np.float32)


class Lag:
    """Recursive temporal filtering: each output keeps ``weight`` of the previous one."""

    def __init__(self, weight: float):
        self.weight = float(weight)
        self.previous: np.ndarray | None = None

    def apply(self, grey: np.ndarray) -> np.ndarray:
        if self.weight <= 0.0:
            return grey
        if self.previous is None:
            self.previous = grey
        else:
            self.previous = (1.0 - self.weight) * grey + self.weight * self.previous
        return self.previous
