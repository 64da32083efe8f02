"""The chest behind the heart, as X-ray attenuation (log domain, dimensionless).

Three layers, because they move differently: the chest wall (soft tissue, ribs,
diaphragm dome and the liver under it) follows respiration; the heart shadow follows the
heart; the spine stays put. Values are line integrals of attenuation, so layers add; the
imaging step turns the sum into counts. What a real coronary run shows and these layers
imitate: a darker heart shadow over brighter lungs, diagonal rib bands with denser
cortical edges, a dark dome where the diaphragm and liver begin, a vertebral column
with its discs, and slow soft-tissue texture.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass
class Anatomy:
    chest: np.ndarray  # moves with respiration
    heart: np.ndarray  # moves with the heart
    spine: np.ndarray  # static
    heart_center: tuple[float, float]
    heart_radius: float


def _smooth_noise(rng: np.random.Generator, size: int, sigma: float) -> np.ndarray:
    small = max(4, int(size / sigma))
    field = rng.standard_normal((small, small)).astype(np.float32)
    field = cv2.resize(field, (size, size), interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(field, (0, 0), sigma / 3)


def _soft_step(value: np.ndarray, width: float) -> np.ndarray:
    return 0.5 + 0.5 * np.tanh(value / max(width, 1e-3))


def _ribs(rng: np.random.Generator, size: int, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """A few rib shadows: oblique arcs with denser cortical edges, each a little different."""
    scale = size / 512.0
    ribs = np.zeros((size, size), np.float32)
    tilt = rng.uniform(0.3, 0.9) * rng.choice([-1, 1])
    curvature = rng.uniform(0.0006, 0.0018) / scale
    u = x * np.sin(tilt) + y * np.cos(tilt)
    v = x * np.cos(tilt) - y * np.sin(tilt)
    v0 = rng.uniform(0.2, 0.8) * size
    bent = u + curvature * (v - v0) ** 2
    position = float(bent.min()) + rng.uniform(0, 60) * scale
    end = float(bent.max())
    while position < end:
        width = rng.uniform(20, 32) * scale
        phase = bent - position
        inside = ((phase > 0) & (phase < width)).astype(np.float32)
        edge_distance = np.minimum(np.abs(phase), np.abs(width - phase))
        cortex = np.exp(-(edge_distance / (2.0 * scale)) ** 2)
        strength = rng.uniform(0.3, 1.0)
        ribs += strength * (0.07 * inside + 0.07 * cortex)
        position += width + rng.uniform(25, 55) * scale
    return cv2.GaussianBlur(ribs, (0, 0), 1.5 * scale)


def build_anatomy(rng: np.random.Generator, size: int) -> Anatomy:
    scale = size / 512.0
    coords = np.arange(size, dtype=np.float32)
    x, y = np.meshgrid(coords, coords)

    heart_center = (rng.uniform(0.4, 0.65) * size, rng.uniform(0.5, 0.7) * size)
    heart_radius = rng.uniform(0.42, 0.6) * size
    hx = (x - heart_center[0]) / (heart_radius * rng.uniform(1.0, 1.25))
    hy = (y - heart_center[1]) / heart_radius
    heart = (rng.uniform(0.3, 0.55) * _soft_step(1.0 - np.sqrt(hx ** 2 + hy ** 2), 0.2)).astype(np.float32)
    heart += 0.08 * _smooth_noise(rng, size, 60 * scale) * (heart > 0.05)

    # Soft tissue: a smooth gradient (obliquity, patient thickness) plus slow texture.
    angle = rng.uniform(0, 2 * np.pi)
    gradient = ((x - size / 2) * np.cos(angle) + (y - size / 2) * np.sin(angle)) / size
    chest = 0.3 + rng.uniform(0.2, 0.5) * gradient + 0.05 * _smooth_noise(rng, size, 90 * scale)
    # Lung markings and overlapping soft tissue: mid-frequency mottle.
    chest += (0.05 * _smooth_noise(rng, size, 30 * scale) + 0.035 * _smooth_noise(rng, size, 12 * scale)
              + 0.02 * _smooth_noise(rng, size, 5 * scale))
    chest += _ribs(rng, size, x, y)

    # Diaphragm dome, liver beneath it: dense, with a sharp but smooth upper edge.
    dome_x = rng.uniform(0.2, 0.8) * size
    dome_y = rng.uniform(0.72, 1.0) * size
    dome_curve = rng.uniform(0.6, 1.4) / size
    dome = y - (dome_y + dome_curve * (x - dome_x) ** 2)
    chest += rng.uniform(0.3, 0.55) * _soft_step(dome, 6 * scale)

    # Spine: vertebral bodies with lighter disc spaces, often at one side in oblique views.
    spine_x = rng.uniform(-0.1, 1.1) * size
    spine_half = rng.uniform(38, 55) * scale
    column = _soft_step(spine_half - np.abs(x - spine_x - 0.04 * (y - size / 2)), 10 * scale)
    disc_period = rng.uniform(70, 95) * scale
    discs = 0.5 + 0.5 * np.cos(2 * np.pi * (y - rng.uniform(0, disc_period)) / disc_period)
    spine = (column * (rng.uniform(0.08, 0.22) - 0.05 * discs ** 8)).astype(np.float32)
    spine = cv2.GaussianBlur(spine, (0, 0), 2 * scale)

    return Anatomy(chest.astype(np.float32), heart.astype(np.float32), spine, heart_center, heart_radius)


@dataclass(frozen=True)
class FieldOfView:
    """What the detector sees: the image-intensifier circle or collimated rectangle."""

    mask: np.ndarray  # (H, W) float32, 1 inside, 0 outside, soft edge
    vignette: np.ndarray  # (H, W) float32, relative exposure inside the field

    @classmethod
    def random(cls, rng: np.random.Generator, size: int, kind: str | None = None) -> "FieldOfView":
        """``kind`` is the field family: "circle" (image intensifier), "collimated" (shutters,
        some tilted) or "open" (the flat panel's whole area)."""
        scale = size / 512.0
        coords = np.arange(size, dtype=np.float32) + 0.5
        x, y = np.meshgrid(coords, coords)
        u = rng.uniform(size=13)  # as many draws whatever the kind
        kind = kind or ("circle" if u[12] < 0.45 else "collimated")
        center = (size / 2 + (24 * u[0] - 12) * scale, size / 2 + (24 * u[1] - 12) * scale)
        r = np.hypot(x - center[0], y - center[1])
        if kind == "circle":
            radius = (0.42 + 0.1 * u[2]) * size
            mask = _soft_step(radius - r, (1.0 + 2.0 * u[10]) * scale)
            vignette = 1.0 - (0.2 + 0.3 * u[11]) * (r / radius) ** 2
        elif kind == "collimated":
            # Four shutters, each at its own depth and a small tilt.
            edges = []
            for side, (depth, tilt) in enumerate(zip((3 + 40 * u[2:6] ** 2) * scale, (u[6:10] - 0.5) * 0.12)):
                along = (x, size - x, y, size - y)[side]
                across = (y, y, x, x)[side] - size / 2
                edges.append(along - depth - tilt * across)
            mask = _soft_step(np.minimum.reduce(edges), (0.8 + 1.5 * u[10]) * scale)
            vignette = 1.0 - (0.1 + 0.25 * u[11]) * (r / (0.7 * size)) ** 2
        else:
            mask = np.ones((size, size), np.float32)
            vignette = 1.0 - (0.05 + 0.2 * u[11]) * (r / (0.7 * size)) ** 2
        return cls(mask.astype(np.float32), np.clip(vignette, 0.2, 1.0).astype(np.float32))
