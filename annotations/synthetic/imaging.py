"""From attenuation to the 8-bit frames a cine run stores.

Fluoroscopy: counts = dose x exp(-attenuation) x vignette, Poisson noise (Gaussian
approximation, exact enough above ~20 counts), then the log mapping of a real XA chain to
grey levels (dense = dark, MONOCHROME2). Subtracted (DSA/roadmap): the anatomy mask is
subtracted in the log domain, so what remains is contrast, devices, the misregistration
of anything that moved since the mask, and amplified noise on a flat grey. System blur
acts on the signal before the noise; a lighter blur after it gives the noise the
two-pixel grain the real runs show (their JPEG/video chains smooth it too).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np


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

    @classmethod
    def random(cls, rng: np.random.Generator, look: str, frames: int, size: int) -> "Exposure":
        scale = size / 512.0
        low = set()
        for _ in range(int(rng.integers(0, 3))):  # a few bursts of under-exposed frames
            start, length = int(rng.integers(0, frames)), int(rng.integers(1, 4))
            low.update(range(start, min(frames, start + length)))
        if look == "dsa":
            gain, offset = rng.uniform(70, 110), rng.uniform(100, 165)
        else:
            # Fluoroscopy offsets are set by the automatic brightness control (see with_brightness).
            gain, offset = rng.uniform(85, 125), rng.uniform(60, 120)
        return cls(
            look=look, counts=float(rng.uniform(700, 2500) * (1.0 if look == "fluoro" else 2.0)),
            low_dose_frames=frozenset(low), low_dose_factor=float(rng.uniform(0.015, 0.06)),
            system_blur=float(rng.uniform(0.6, 1.1) * scale), grain_blur=float(rng.uniform(0.5, 0.8)),
            gain=float(gain), offset=float(offset),
            sharpen=float(rng.uniform(0.2, 0.6) if look == "dsa" else rng.uniform(0.5, 1.5)),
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
        sigma = self.gain / np.sqrt(max(counts, 1e-3))
        # The grain blur averages roughly (2 * sqrt(pi) * sigma)^2 pixels of white noise.
        return float(sigma / max(1.0, 2 * np.sqrt(np.pi) * self.grain_blur))


def expose(rng: np.random.Generator, exposure: Exposure, frame: int, attenuation: np.ndarray,
           mask_attenuation: np.ndarray | None, vignette: np.ndarray, field: np.ndarray) -> np.ndarray:
    """One 8-bit frame from the total attenuation (and, for DSA, the mask's)."""
    signal = cv2.GaussianBlur(attenuation, (0, 0), exposure.system_blur)
    dose = exposure.dose(frame)
    counts = np.maximum(dose * vignette * np.exp(-signal), 1e-3)
    noisy = counts + np.sqrt(counts) * rng.standard_normal(counts.shape, dtype=np.float32)
    log_image = np.log(np.maximum(noisy, 0.5) / (dose * vignette))  # = -attenuation + noise
    if exposure.look == "dsa":
        # The mask was averaged over many frames: its noise is negligible, the live frame's is not.
        log_image = log_image + cv2.GaussianBlur(mask_attenuation, (0, 0), exposure.system_blur)
        grey = exposure.offset + exposure.gain * log_image
    else:
        grey = exposure.offset + exposure.gain * log_image + exposure.gain * 0.25 * np.log(vignette)
    if frame in exposure.low_dose_frames:
        # The brightness control lags a dropped pulse: the frame is darker as well as noisier.
        grey = grey + 0.1 * exposure.gain * np.log(exposure.low_dose_factor)
    grey = cv2.GaussianBlur(grey, (0, 0), exposure.grain_blur)
    # Angiography systems enhance edges; it is what gives real frames their crisp mottle.
    sigma = 10.0 * grey.shape[0] / 512.0
    grey = grey + exposure.sharpen * (grey - cv2.GaussianBlur(grey, (0, 0), sigma))
    grey = grey * field
    return np.clip(grey + 0.5, 0, 255).astype(np.uint8)
