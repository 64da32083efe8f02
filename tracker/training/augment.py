"""Augmentations fitting X-ray: geometry (rotation, scale) and photometry (gain, noise, blur).

Geometry is applied inside the crop's affine warp (processing.py) so that a frame is
resampled once; photometry is applied to the crop afterwards.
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


def photometric(crop: np.ndarray, rng: np.random.Generator, config: TrainConfig) -> np.ndarray:
    """Gain and offset within +-intensity_range, Gaussian blur, quantum-like noise."""
    out = crop.astype(np.float32)
    if config.intensity_range > 0:
        gain = 1.0 + rng.uniform(-config.intensity_range, config.intensity_range)
        offset = 255.0 * rng.uniform(-config.intensity_range, config.intensity_range) * 0.5
        out = out * gain + offset
    if config.blur_sigma > 0 and rng.random() < 0.5:
        sigma = rng.uniform(0.3, config.blur_sigma)
        out = cv2.GaussianBlur(out, (0, 0), sigma)
    if config.noise_sigma > 0:
        # X-ray noise is Poisson-like: stronger where more photons arrive (brighter).
        sigma = rng.uniform(0.0, config.noise_sigma)
        level = np.sqrt(np.clip(out, 1.0, 255.0) / 128.0)
        out = out + rng.standard_normal(out.shape).astype(np.float32) * sigma * level
    return np.clip(out, 0.0, 255.0)
