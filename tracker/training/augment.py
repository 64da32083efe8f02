"""Augmentations fitting X-ray: geometry (rotation, scale) and photometry.

Geometry is applied inside the crop's affine warp (processing.py) so that a frame is
resampled once; photometry is applied to the crops afterwards. The photometry of a pair is
drawn once for both crops, as a run's display chain is one for all its frames (gain and offset,
gamma, saturation, a window that leaves few grey levels, JPEG export), and the noise and blur
of each crop apart, as a frame's dose is its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tracker.models.config import TrainConfig


@dataclass(frozen=True)
class Geometry:
    angle_deg: float = 0.0
    scale: float = 1.0


def sample_geometry(rng: np.random.Generator, config: TrainConfig) -> tuple[Geometry, Geometry]:
    """(template, search): a common rotation and scale, and a small extra one for the search.

    The extra part plays the tip turning and the projection changing between frames.
    Half of the pairs keep their geometry: their search crops are plain pixel-aligned
    slices, as the runtime tracker cuts them.
    """
    if rng.random() < 0.5:
        return Geometry(), Geometry()
    angle = rng.uniform(-config.rotation_deg, config.rotation_deg)
    scale = rng.uniform(1.0 - config.scale_range, 1.0 + config.scale_range)
    extra_angle = (rng.uniform(-config.relative_rotation_deg, config.relative_rotation_deg)
                   if config.rotation_deg > 0 and config.relative_rotation_deg > 0 else 0.0)
    extra_scale = rng.uniform(0.97, 1.03) if config.scale_range > 0 else 1.0
    return Geometry(angle, scale), Geometry(angle + extra_angle, scale * extra_scale)


@dataclass(frozen=True)
class DisplayChain:
    """One run's mapping to grey levels, applied to both crops of a pair."""

    gain: float = 1.0
    offset: float = 0.0
    gamma: float = 1.0
    low: float = 0.0  # share of the search crop's darkest grey levels clipped (saturation) ...
    high: float = 0.0  # ... and of its brightest
    levels: int = 256  # grey levels left by the window
    jpeg_quality: int | None = None

    def apply(self, crop: np.ndarray, limits: tuple[float, float] = (0.0, 255.0)) -> np.ndarray:
        """``limits``: where the pair's clipping lies, from ``clip_limits`` of the search crop."""
        out = np.clip(self._tone(crop), *limits)
        if self.levels < 256:
            step = 255.0 / (self.levels - 1)
            out = np.round(out / step) * step
        if self.jpeg_quality is not None:
            encoded = cv2.imencode(".jpg", np.clip(out + 0.5, 0, 255).astype(np.uint8),
                                   [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])[1]
            out = cv2.imdecode(encoded, cv2.IMREAD_GRAYSCALE).astype(np.float32)
        return out.astype(np.float32)

    def clip_limits(self, search: np.ndarray) -> tuple[float, float]:
        """The grey levels (after gain and gamma) where this chain saturates the pair: quantiles of
        the search crop, so that a clipped crop keeps the structure between them."""
        if not self.low and not self.high:
            return 0.0, 255.0
        low, high = np.quantile(self._tone(search), [self.low, 1.0 - self.high])
        return float(low), float(max(high, low + 8.0))

    def _tone(self, crop: np.ndarray) -> np.ndarray:
        out = crop * self.gain + self.offset
        if self.gamma != 1.0:
            out = 255.0 * (np.clip(out, 0.0, 255.0) / 255.0) ** self.gamma
        return out


def sample_display(rng: np.random.Generator, config: TrainConfig) -> DisplayChain:
    spread = config.intensity_range
    if spread <= 0:
        return DisplayChain()
    gamma_span = np.log1p(config.gamma_range)
    low = high = 0.0
    if rng.random() < config.saturation_fraction:
        low, high = rng.uniform(0.0, 0.15), rng.uniform(0.0, 0.15)
    return DisplayChain(
        gain=float(np.exp(rng.uniform(-spread, spread))), offset=float(255.0 * rng.uniform(-spread, spread) * 0.5),
        gamma=float(np.exp(rng.uniform(-gamma_span, gamma_span))), low=float(low), high=float(high),
        levels=int(rng.integers(16, 64)) if rng.random() < config.few_levels_fraction else 256,
        jpeg_quality=int(rng.integers(30, 95)) if rng.random() < config.jpeg_fraction else None)


def photometric_pair(template: np.ndarray, search: np.ndarray, rng: np.random.Generator,
                     config: TrainConfig) -> tuple[np.ndarray, np.ndarray]:
    """Each crop's own blur and noise, then the pair's one display chain."""
    display = sample_display(rng, config)
    template, search = photometric(template, rng, config), photometric(search, rng, config)
    limits = display.clip_limits(search)
    return display.apply(template, limits), display.apply(search, limits)


def photometric(crop: np.ndarray, rng: np.random.Generator, config: TrainConfig) -> np.ndarray:
    """Gaussian blur and quantum-like noise."""
    out = crop.astype(np.float32)
    if config.blur_sigma > 0 and rng.random() < 0.5:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(0.3, config.blur_sigma))
    if config.noise_sigma > 0:
        # X-ray noise is Poisson-like: stronger where more photons arrive (brighter).
        sigma = rng.uniform(0.0, config.noise_sigma)
        level = np.sqrt(np.clip(out, 1.0, 255.0) / 128.0)
        out = out + rng.standard_normal(out.shape).astype(np.float32) * sigma * level
    return np.clip(out, 0.0, 255.0)
