"""Guiding catheter and guidewire.

The catheter comes up from the aorta (the lower image edge) and hooks into the ostium;
its lumen fills with contrast while the operator injects. The guidewire leaves the
catheter tip and runs along one vessel of the tree; the operator advances, pauses and
pulls it back, so its inserted length follows a random piecewise-linear schedule. The
wire is thin and faint; its distal segment (the radiopaque coil, 10 to 30 mm) is
thicker and denser, and the tip box sits around that segment's distal end.
Devices are drawn each frame from their moved centrelines (cheap polylines), as
attenuation added to the scene.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_SHIFT = 4  # cv2 sub-pixel bits
_ONE = 1 << _SHIFT
# cv2 centres a point p on pixel *index* p, whose centre lies at p + 0.5 in the pixel-corner coordinates
# that boxes, LabelMe and the tracker's crops use (pixel i spans [i, i + 1)). The scene's points are
# cv2's; a label made from one adds this.
TO_CORNERS = 0.5


def resample(points: np.ndarray, step: float) -> np.ndarray:
    """Points spaced ``step`` px apart along a polyline."""
    lengths = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    # The count must not depend on the last bits: vessels grow in steps of exactly 2 px, so their
    # length is a whole number of px give or take rounding, and the rounding differs between
    # machines (numpy's SIMD sin and cos). A sample more or less changes how many random numbers the
    # wire draws, and so the whole run; a length within 1/1000 step of a whole step counts as one.
    samples = np.arange(int(np.floor(lengths[-1] / step + 1e-3)) + 1) * step
    return np.stack([np.interp(samples, lengths, points[:, 0]), np.interp(samples, lengths, points[:, 1])],
                    axis=1).astype(np.float32)


def arc_lengths(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))]).astype(np.float32)


def _bezier(p0, p1, p2, p3, count: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, count)[:, None]
    return ((1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * p1 + 3 * (1 - t) * t ** 2 * p2 + t ** 3 * p3).astype(np.float32)


def catheter_path(rng: np.random.Generator, size: int, ostium: tuple[float, float],
                  vessel_heading: float) -> np.ndarray:
    """From the ostium back over the aortic root and down out of the image."""
    scale = size / 512.0
    o = np.asarray(ostium, dtype=np.float32)
    back = vessel_heading + np.pi + rng.uniform(-0.5, 0.5)
    p1 = o + rng.uniform(50, 90) * scale * np.array([np.cos(back), np.sin(back)], np.float32)
    # The aortic root lies on the far side of the ostium from the tree, and below it.
    side = np.sign(np.cos(back)) or 1.0
    aorta_x = np.clip(o[0] + side * rng.uniform(30, 110) * scale, 0.1 * size, 0.9 * size)
    p2 = np.array([aorta_x, o[1] + rng.uniform(40, 130) * scale], np.float32)
    p3 = np.array([aorta_x + rng.uniform(-180, 180) * scale, size * 1.1], np.float32)
    return resample(_bezier(o, p1, p2, p3, 200), 3.0 * scale)


@dataclass(frozen=True)
class InsertionSchedule:
    """Inserted wire length beyond the catheter tip, per frame (px)."""

    lengths: np.ndarray

    @classmethod
    def random(cls, rng: np.random.Generator, frames: int, frame_time_ms: float,
               min_length: float, max_length: float, scale: float) -> "InsertionSchedule":
        dt = frame_time_ms / 1000.0
        lengths = np.empty(frames, np.float32)
        current = rng.uniform(min_length, min_length + 0.6 * (max_length - min_length))
        frame = 0
        while frame < frames:
            action = rng.choice(["advance", "pause", "retract"], p=[0.45, 0.35, 0.2])
            duration = int(rng.integers(4, 25))
            # Advancing at 4-24 mm/s, like the catheter of the Ambrosini run (~5 px/frame at 512 px).
            speed = {"advance": rng.uniform(15, 80), "pause": 0.0, "retract": -rng.uniform(15, 60)}[action] * scale
            for _ in range(duration):
                if frame >= frames:
                    break
                # A hand on the wire is never perfectly still: small to-and-fro.
                current = float(np.clip(current + speed * dt + rng.normal(0, 0.4 * scale), min_length, max_length))
                lengths[frame] = current
                frame += 1
        return cls(lengths)


@dataclass(frozen=True)
class Guidewire:
    path: np.ndarray  # (K, 2) reference points along the vessel from the ostium, 1 px apart
    along: np.ndarray  # (K,) arc length
    tip_segment: float  # px of radiopaque distal coil
    shaft_width: float
    tip_width: float
    shaft_density: float
    tip_density: float

    def reference_points(self, inserted: float) -> np.ndarray:
        """Wire centreline in the reference frame, ostium first, tip last."""
        end = int(np.searchsorted(self.along, inserted))
        if end >= len(self.path):
            return self.path
        end = max(end, 1)
        fraction = (inserted - self.along[end - 1]) / max(self.along[end] - self.along[end - 1], 1e-6)
        last = self.path[end - 1] + fraction * (self.path[end] - self.path[end - 1])
        return np.vstack([self.path[:end], last[None]])


def wire_along_vessel(rng: np.random.Generator, centreline: np.ndarray, radii: np.ndarray,
                      scale: float, pixel_spacing_mm: float) -> Guidewire:
    """A wire that hugs one side of the lumen, then the other, as real wires do."""
    dense = resample(centreline, 1.0)
    r = np.interp(np.linspace(0, 1, len(dense)), np.linspace(0, 1, len(radii)), radii).astype(np.float32)
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-6)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    wander = np.cumsum(rng.normal(0, 1, len(dense)))
    wander = cv2.GaussianBlur(wander.astype(np.float32).reshape(1, -1), (0, 0), 15).ravel()
    wander = np.clip(wander / (np.abs(wander).max() + 1e-6), -1, 1) * 0.5
    path = dense + normal * (wander * r)[:, None]
    return Guidewire(
        path=path.astype(np.float32), along=arc_lengths(path),
        tip_segment=float(rng.uniform(10, 30) / pixel_spacing_mm),
        shaft_width=float(rng.uniform(0.9, 1.3) * scale),
        tip_width=float(rng.uniform(1.6, 2.3) * scale),
        shaft_density=float(rng.uniform(0.16, 0.26)),
        tip_density=float(rng.uniform(0.4, 0.65)),
    )


def _polyline(canvas: np.ndarray, points: np.ndarray, width: float) -> None:
    if len(points) < 2:
        return
    fixed = np.round(points * _ONE).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(canvas, [fixed], False, 255, max(1, int(round(width))), cv2.LINE_AA, _SHIFT)


def draw_wire(canvas: np.ndarray, wire: Guidewire, points: np.ndarray) -> np.ndarray:
    """Attenuation of the wire whose moved centreline is ``points`` (ostium .. tip)."""
    canvas[:] = 0
    along = arc_lengths(points)
    tip_start = int(np.searchsorted(along, along[-1] - wire.tip_segment))
    _polyline(canvas, points[: tip_start + 1], wire.shaft_width)
    shaft = canvas.astype(np.float32) * (wire.shaft_density / 255.0)
    canvas[:] = 0
    _polyline(canvas, points[tip_start:], wire.tip_width)
    tip = canvas.astype(np.float32) * (wire.tip_density / 255.0)
    return np.maximum(shaft, tip)


def draw_catheter(canvas: np.ndarray, points: np.ndarray, width: float, wall_density: float,
                  lumen_contrast: float) -> np.ndarray:
    """A hollow tube: the walls project denser than the lumen, unless contrast fills it."""
    canvas[:] = 0
    _polyline(canvas, points, width)
    outer = canvas.astype(np.float32) / 255.0
    canvas[:] = 0
    _polyline(canvas, points, width * 0.5)
    lumen = canvas.astype(np.float32) / 255.0
    return outer * wall_density + lumen * (lumen_contrast - 0.2 * wall_density)
