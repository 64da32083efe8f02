"""Cardiac and respiratory motion of the scene, and the table's pans.

One smooth displacement field moves everything that lies on the heart (vessels, the
guiding catheter's distal end, the guidewire and what rides it) and, with less weight,
the chest around it. Its shape follows what the real runs show: a sharp systolic
contraction once per beat (about 1 to 1.3 Hz), a slower diastolic return with a pause
before the next beat, beat-to-beat variation, and a slow respiratory drift of a few
millimetres. The catheter-tip trajectory in the Ambrosini TACE run moves about 4 px per
frame (max 16 px at 512 px) from breathing and advancement alone; coronary runs add the
heartbeat. The motion family scales the amplitudes: over the mix, the target moves about
9 px a frame at 15 fps (99 % of steps under about 27 px), twice that at 7.5 fps. Some runs
pan the table, sliding the whole patient under the field.

Points are moved with the forward field; images are warped with ``cv2.remap`` using a
two-step fixed-point inverse of that field, which is sub-pixel for fields this smooth.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


# Amplitude factor per motion family, from a uniform draw.
_STRENGTH = {"calm": lambda u: 0.55 + 0.25 * u, "typical": lambda u: 0.85 + 0.3 * u, "strong": lambda u: 1.15 + 0.2 * u}


def cardiac_waveform(phase: np.ndarray, systole_fraction: float) -> np.ndarray:
    """Contraction in [0, 1] over one beat: fast rise in systole, slower fall, then rest."""
    phase = np.mod(phase, 1.0)
    rise = np.clip(phase / systole_fraction, 0.0, 1.0)
    contraction = 0.5 - 0.5 * np.cos(np.pi * rise)
    fall_end = min(0.95, systole_fraction + 0.4)
    fall = np.clip((phase - systole_fraction) / (fall_end - systole_fraction), 0.0, 1.0)
    relaxation = 0.5 - 0.5 * np.cos(np.pi * fall)
    return np.where(phase < systole_fraction, contraction, 1.0 - relaxation)


@dataclass(frozen=True)
class MotionModel:
    size: int
    heart_center: tuple[float, float]
    heart_radius: float
    beat_phases: np.ndarray  # per frame, cumulative beats (float)
    systole_fraction: float
    cardiac_translation: tuple[float, float]  # px at full contraction
    cardiac_loop: tuple[float, float]  # the return path is offset: a loop, not a line
    contraction: float  # fractional shrink towards the heart centre at full contraction
    twist: float  # radians at full contraction
    respiration: np.ndarray  # (N, 2) px per frame
    pan: np.ndarray | None = None  # (N, 2) px per frame the table moves the whole patient (None: still)

    @classmethod
    def random(cls, rng: np.random.Generator, frames: int, size: int, frame_time_ms: float,
               heart_center: tuple[float, float], heart_radius: float, strength: str = "typical",
               pan: bool = False) -> "MotionModel":
        """``strength`` is the motion family: "calm", "typical" or "strong" scale the cardiac and
        respiratory amplitudes (a sedated patient, most runs, a vigorous heart and deep breaths);
        ``pan``: the operator moves the table during the run, so the field slides over the patient."""
        scale = size / 512.0 * _STRENGTH[strength](rng.uniform())
        seconds = np.arange(frames) * frame_time_ms / 1000.0
        heart_rate_hz = rng.uniform(0.95, 1.35)
        # Beat-to-beat variability: the instantaneous rate wanders by a few percent.
        rate = heart_rate_hz * (1.0 + 0.04 * np.sin(2 * np.pi * seconds / rng.uniform(3, 7) + rng.uniform(0, 6.3)))
        beats = rng.uniform(0, 1) + np.concatenate([[0.0], np.cumsum(rate[1:] * np.diff(seconds))])
        angle = rng.uniform(0, 2 * np.pi)
        amplitude = rng.uniform(36.0, 56.0) * scale
        translation = (amplitude * np.cos(angle), amplitude * np.sin(angle))
        loop_size = rng.uniform(0.15, 0.4) * amplitude
        loop = (-translation[1] / amplitude * loop_size, translation[0] / amplitude * loop_size)
        breath_period_s = rng.uniform(3.5, 6.0)
        breath_amplitude = rng.uniform(8.0, 26.0) * scale
        breath_direction = rng.uniform(np.pi * 0.35, np.pi * 0.65)  # mostly cranio-caudal
        breath = breath_amplitude * (0.5 - 0.5 * np.cos(2 * np.pi * seconds / breath_period_s + rng.uniform(0, 6.3)))
        respiration = np.stack([breath * np.cos(breath_direction), breath * np.sin(breath_direction)], axis=1)
        # A pan: 20-45 % of the field in 1.5-4 s, smoothly started and stopped.
        distance, heading = rng.uniform(0.2, 0.45) * size, rng.uniform(0, 2 * np.pi)
        start, duration = rng.uniform(0.0, 0.6) * seconds[-1], rng.uniform(1.5, 4.0)
        ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip((seconds - start) / duration, 0.0, 1.0))
        table = np.stack([ramp * distance * np.cos(heading), ramp * distance * np.sin(heading)], axis=1)
        return cls(
            size=size, heart_center=heart_center, heart_radius=heart_radius,
            beat_phases=beats, systole_fraction=rng.uniform(0.25, 0.35),
            cardiac_translation=translation, cardiac_loop=loop,
            contraction=rng.uniform(0.06, 0.14), twist=rng.uniform(-0.08, 0.08),
            respiration=respiration, pan=table.astype(np.float32) if pan else None,
        )

    def chest_shift(self, frame: int) -> np.ndarray:
        """How far the chest wall (and all that lies on it) has moved at ``frame``: breathing and the table."""
        return self.respiration[frame] + (0.0 if self.pan is None else self.pan[frame])

    def _cardiac_weight(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """1 on the heart, falling off smoothly outside it (the chest wall barely moves)."""
        cx, cy = self.heart_center
        r2 = ((x - cx) ** 2 + (y - cy) ** 2) / (1.6 * self.heart_radius) ** 2
        return np.exp(-np.maximum(r2 - 0.35, 0.0) * 1.5)

    def displacement(self, frame: int, x: np.ndarray, y: np.ndarray, cardiac: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Forward displacement (dx, dy) of reference points (x, y) at ``frame``."""
        shift = self.chest_shift(frame)
        dx = np.full_like(x, shift[0], dtype=np.float32)
        dy = np.full_like(y, shift[1], dtype=np.float32)
        if not cardiac:
            return dx, dy
        phase = float(np.mod(self.beat_phases[frame], 1.0))
        c = float(cardiac_waveform(np.asarray(phase), self.systole_fraction))
        # The return path is offset sideways, so a point draws a loop, as real tips do.
        loop = np.sin(np.pi * c) * (1.0 if phase >= self.systole_fraction else -1.0)
        cx, cy = self.heart_center
        rx, ry = x - cx, y - cy
        shrink, twist = -self.contraction * c, self.twist * c
        cdx = shrink * rx - twist * ry + c * self.cardiac_translation[0] + loop * self.cardiac_loop[0]
        cdy = shrink * ry + twist * rx + c * self.cardiac_translation[1] + loop * self.cardiac_loop[1]
        weight = self._cardiac_weight(x, y)
        return (dx + weight * cdx).astype(np.float32), (dy + weight * cdy).astype(np.float32)

    def move_points(self, frame: int, points: np.ndarray, cardiac: bool = True) -> np.ndarray:
        points = np.asarray(points, dtype=np.float32)
        dx, dy = self.displacement(frame, points[..., 0], points[..., 1], cardiac)
        return np.stack([points[..., 0] + dx, points[..., 1] + dy], axis=-1)

    def inverse_maps(self, frame: int, grid: "WarpGrid", cardiac: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Maps for ``cv2.remap``: where each output pixel comes from in the reference."""
        gx, gy = grid.coarse_x, grid.coarse_y
        sx, sy = gx.copy(), gy.copy()
        for _ in range(3):
            dx, dy = self.displacement(frame, sx, sy, cardiac)
            sx, sy = gx - dx, gy - dy
        return grid.upsample((sx - gx).astype(np.float32), (sy - gy).astype(np.float32))


class WarpGrid:
    """Pixel-centre grid, evaluated coarsely (the field is smooth) and upsampled."""

    def __init__(self, size: int, step: int = 8):
        self.size = size
        self.step = step
        n = size // step
        # Coarse samples at the centres of step x step blocks, so cv2.resize lines them up.
        coords = (np.arange(n, dtype=np.float32) + 0.5) * step - 0.5
        self.coarse_x, self.coarse_y = np.meshgrid(coords, coords)
        full = np.arange(size, dtype=np.float32)
        self.full_x, self.full_y = np.meshgrid(full, full)

    def upsample(self, offset_x: np.ndarray, offset_y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full-resolution source maps from coarse offsets (source minus destination)."""
        size = (self.size, self.size)
        return (self.full_x + cv2.resize(offset_x, size, interpolation=cv2.INTER_LINEAR),
                self.full_y + cv2.resize(offset_y, size, interpolation=cv2.INTER_LINEAR))


def warp(image: np.ndarray, maps: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    return cv2.remap(image, maps[0], maps[1], interpolation=cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REFLECT)
