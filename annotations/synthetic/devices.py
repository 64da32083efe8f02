"""Guiding catheter, guidewire, and drawing them.

The catheter comes up from the aorta (the lower image edge) and hooks into the ostium;
its lumen fills with contrast while the operator injects, and its end rides to and fro
in the ostium. The guidewire leaves the catheter and runs along one vessel of the tree;
the operator advances, pauses and pulls it back, so its inserted length follows a
random piecewise-linear schedule. The wire is thin and faint; its distal segment (the
radiopaque coil) is thicker and denser. Devices that ride the wire (targets.py) are
placed by arc length along the same reference path.

Everything is drawn each frame from moved centrelines (cheap polylines) as attenuation,
inside the bounding box of the device only.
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


@dataclass(frozen=True)
class Path:
    """A reference centreline with its arc length, cut by arc length."""

    points: np.ndarray  # (K, 2)
    along: np.ndarray  # (K,)

    @classmethod
    def of(cls, points: np.ndarray) -> "Path":
        points = np.asarray(points, np.float32)
        return cls(points, arc_lengths(points))

    @property
    def length(self) -> float:
        return float(self.along[-1])

    def point_at(self, s: float) -> np.ndarray:
        s = float(np.clip(s, 0.0, self.length))
        return np.array([np.interp(s, self.along, self.points[:, 0]), np.interp(s, self.along, self.points[:, 1])],
                        np.float32)

    def segment(self, start: float, end: float) -> np.ndarray:
        """The polyline from arc length ``start`` to ``end`` (at least its two end points)."""
        start, end = float(np.clip(start, 0.0, self.length)), float(np.clip(end, 0.0, self.length))
        if end <= start:
            return np.stack([self.point_at(start), self.point_at(start)])
        first = int(np.searchsorted(self.along, start, side="right"))
        last = int(np.searchsorted(self.along, end, side="left"))
        return np.vstack([self.point_at(start)[None], self.points[first:last], self.point_at(end)[None]])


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
    """Inserted length of a device along its path, per frame (px)."""

    lengths: np.ndarray

    @classmethod
    def random(cls, rng: np.random.Generator, frames: int, frame_time_ms: float,
               min_length: float, max_length: float, scale: float, speed: float = 1.0) -> "InsertionSchedule":
        dt = frame_time_ms / 1000.0
        lengths = np.empty(frames, np.float32)
        current = rng.uniform(min_length, min_length + 0.6 * (max_length - min_length))
        frame = 0
        while frame < frames:
            action = rng.choice(["advance", "pause", "retract"], p=[0.45, 0.35, 0.2])
            duration = int(rng.integers(4, 25))
            # Advancing at 4-24 mm/s, like the catheter of the Ambrosini run (~5 px/frame at 512 px).
            rate = {"advance": rng.uniform(15, 80), "pause": 0.0, "retract": -rng.uniform(15, 60)}[action]
            for _ in range(duration):
                if frame >= frames:
                    break
                # A hand on the wire is never perfectly still: small to-and-fro.
                current = float(np.clip(current + speed * rate * scale * dt + rng.normal(0, 0.4 * scale),
                                        min_length, max_length))
                lengths[frame] = current
                frame += 1
        return cls(lengths)


@dataclass(frozen=True)
class Guidewire:
    path: np.ndarray  # (K, 2) reference points, 1 px apart: inside the catheter's end, then along the vessel
    along: np.ndarray  # (K,) arc length
    tip_segment: float  # px of radiopaque distal coil
    shaft_width: float
    tip_width: float
    shaft_density: float
    tip_density: float
    entry: float = 0.0  # arc length where the wire leaves the catheter

    @property
    def reference(self) -> Path:
        return Path(self.path, self.along)

    def reference_points(self, inserted: float) -> np.ndarray:
        """Wire centreline in the reference frame, proximal first, tip last."""
        end = int(np.searchsorted(self.along, inserted))
        if end >= len(self.path):
            return self.path
        end = max(end, 1)
        fraction = (inserted - self.along[end - 1]) / max(self.along[end] - self.along[end - 1], 1e-6)
        last = self.path[end - 1] + fraction * (self.path[end] - self.path[end - 1])
        return np.vstack([self.path[:end], last[None]])

    def strokes(self, points: np.ndarray) -> list["Stroke"]:
        """The shaft and the coil of the wire whose moved centreline is ``points``."""
        along = arc_lengths(points)
        tip_start = int(np.searchsorted(along, along[-1] - self.tip_segment))
        return [Stroke(points[: tip_start + 1], self.shaft_width, self.shaft_density),
                Stroke(points[tip_start:], self.tip_width, self.tip_density)]


def wire_along_vessel(rng: np.random.Generator, centreline: np.ndarray, radii: np.ndarray, scale: float,
                      pixel_spacing_mm: float, inside: np.ndarray | None = None) -> Guidewire:
    """A wire that hugs one side of the lumen, then the other, as real wires do; ``inside`` is the
    stretch of catheter (its end first) the wire runs through before it leaves it."""
    dense = resample(centreline, 1.0)
    r = np.interp(np.linspace(0, 1, len(dense)), np.linspace(0, 1, len(radii)), radii).astype(np.float32)
    tangent = np.gradient(dense, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-6)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    wander = np.cumsum(rng.normal(0, 1, len(dense)))
    wander = cv2.GaussianBlur(wander.astype(np.float32).reshape(1, -1), (0, 0), 15).ravel()
    wander = np.clip(wander / (np.abs(wander).max() + 1e-6), -1, 1) * 0.5
    path = dense + normal * (wander * r)[:, None]
    entry = 0
    if inside is not None and len(inside) > 1:
        inside_points = resample(np.asarray(inside, np.float32)[::-1], 1.0)[:-1]
        path, entry = np.vstack([inside_points, path]), len(inside_points)
    along = arc_lengths(path)
    return Guidewire(
        path=path.astype(np.float32), along=along, entry=float(along[entry]),
        tip_segment=float(rng.uniform(6, 40) / pixel_spacing_mm),
        shaft_width=float(rng.uniform(0.7, 1.5) * scale),
        tip_width=float(rng.uniform(1.2, 3.0) * scale),
        shaft_density=float(rng.uniform(0.1, 0.3)),
        tip_density=float(rng.uniform(0.25, 0.8)),
    )


@dataclass(frozen=True)
class Catheter:
    """The guiding catheter: a hollow tube whose end (``points(0)[0]``) sits in the ostium."""

    path: Path  # reference centreline, its end first
    width: float
    wall_density: float
    tip_band: float  # extra density of a radiopaque soft tip (0 where it has none)
    tip_band_length: float
    engagement: np.ndarray  # (N,) px the end is pulled back along its path, per frame

    def points(self, frame: int) -> np.ndarray:
        return self.path.segment(float(self.engagement[frame]), self.path.length)

    def strokes(self, points: np.ndarray, lumen_contrast: float) -> list["Stroke"]:
        """Walls denser than the lumen, unless contrast fills it; a soft tip band at the end."""
        strokes = [Stroke(points, self.width, self.wall_density),
                   Stroke(points, self.width * 0.5, lumen_contrast - 0.2 * self.wall_density, add=True)]
        if self.tip_band > 0:
            band = Path.of(points).segment(0.0, self.tip_band_length)
            strokes.append(Stroke(band, self.width, self.tip_band, add=True))
        return strokes


@dataclass(frozen=True)
class Stroke:
    """A polyline of attenuation: ``density`` across ``width`` px."""

    points: np.ndarray  # (K, 2) cv2 coordinates, moved
    width: float
    density: float
    add: bool = False  # add onto the device's other strokes (a lumen, a band) instead of taking the max


@dataclass
class DeviceLayer:
    """One device drawn inside its bounding box ``rows`` x ``cols`` of the frame."""

    rows: slice
    cols: slice
    layer: np.ndarray

    def peak_near(self, point: np.ndarray, radius: int = 2) -> float:
        """The device's densest attenuation within ``radius`` px of ``point`` (0 if it lies elsewhere)."""
        col, row = int(round(float(point[0]))) - self.cols.start, int(round(float(point[1]))) - self.rows.start
        window = self.layer[max(row - radius, 0):max(row + radius + 1, 0), max(col - radius, 0):max(col + radius + 1, 0)]
        return float(window.max()) if window.size else 0.0

    def add_to(self, frame: np.ndarray) -> None:
        frame[self.rows, self.cols] += self.layer


def draw_device(strokes: list[Stroke], size: int) -> DeviceLayer | None:
    """Rasterise a device's strokes (anti-aliased, sub-pixel) inside their bounding box."""
    strokes = [s for s in strokes if len(s.points) >= 2 and s.density != 0.0]
    if not strokes:
        return None
    points = np.concatenate([s.points for s in strokes])
    margin = max(s.width for s in strokes) / 2 + 2
    x0, y0 = (int(np.clip(np.floor(v - margin), 0, size)) for v in points.min(axis=0))
    x1, y1 = (int(np.clip(np.ceil(v + margin) + 1, 0, size)) for v in points.max(axis=0))
    if x1 <= x0 or y1 <= y0:
        return None
    origin = np.array([x0, y0], np.float32)
    layer = np.zeros((y1 - y0, x1 - x0), np.float32)
    canvas = np.empty((y1 - y0, x1 - x0), np.uint8)
    for stroke in strokes:
        canvas[:] = 0
        fixed = np.round((stroke.points - origin) * _ONE).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(canvas, [fixed], False, 255, max(1, int(round(stroke.width))), cv2.LINE_AA, _SHIFT)
        drawn = canvas.astype(np.float32) * (stroke.density / 255.0)
        if stroke.add:
            layer += drawn
        else:
            np.maximum(layer, drawn, out=layer)
    return DeviceLayer(slice(y0, y1), slice(x0, x1), layer)


def draw_wire(canvas: np.ndarray, wire: Guidewire, points: np.ndarray) -> np.ndarray:
    """Attenuation of the wire whose moved centreline is ``points``, as a full frame like ``canvas``."""
    frame = np.zeros(canvas.shape, np.float32)
    drawn = draw_device(wire.strokes(points), canvas.shape[0])
    if drawn is not None:
        drawn.add_to(frame)
    return frame
