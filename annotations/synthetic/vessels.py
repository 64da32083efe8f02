"""A branching coronary tree and its contrast bolus.

The tree grows from the ostium (where the guiding catheter engages) as smooth random
walks that taper, wiggle more as they thin, and branch at acute angles, the way a left or
right coronary tree looks in a cine run. It is drawn once, in the heart's reference
frame, as two maps: projected vessel thickness and distance along the tree from the
ostium. The bolus is then a cheap per-frame function of the distance map: contrast
arrives proximal-first, stays while the injection lasts and washes out proximal-first.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

_SUPERSAMPLE = 2


@dataclass
class Segment:
    points: np.ndarray  # (K, 2) reference coordinates, px
    radii: np.ndarray  # (K,) px
    distance: np.ndarray  # (K,) px along the tree from the ostium
    parent: int | None
    depth: int
    children: list[int] = field(default_factory=list)


@dataclass
class VesselTree:
    segments: list[Segment]
    thickness: np.ndarray  # (H, W) float32, projected thickness in px
    distance: np.ndarray  # (H, W) float32, px along the tree; inf off the tree

    def path_to(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Centreline points and radii from the ostium to the end of segment ``index``."""
        chain = []
        while index is not None:
            chain.append(index)
            index = self.segments[index].parent
        chain.reverse()
        points, radii = [], []
        for position, i in enumerate(chain):
            segment = self.segments[i]
            start = 0 if position == 0 else 1  # a child's first point is its parent's
            if position + 1 < len(chain):
                # Stop the parent where the child leaves it.
                child = self.segments[chain[position + 1]]
                stop = int(np.argmin(np.hypot(*(segment.points - child.points[0]).T))) + 1
            else:
                stop = len(segment.points)
            points.append(segment.points[start:stop])
            radii.append(segment.radii[start:stop])
        return np.concatenate(points), np.concatenate(radii)

    def wire_paths(self, min_length: float) -> list[int]:
        """Segments a guidewire can be steered into: not too far down the tree, and long enough."""
        good = []
        for index, segment in enumerate(self.segments):
            if segment.depth <= 2 and segment.distance[-1] >= min_length:
                good.append(index)
        return good


def _grow(rng: np.random.Generator, start: np.ndarray, heading: float, radius: float,
          length: float, bounds: tuple[float, float], scale: float, curl: float) -> tuple[np.ndarray, np.ndarray]:
    step = 2.0 * scale
    count = max(2, int(length / step))
    low, high = bounds
    points = [start.astype(np.float64)]
    radii = [radius]
    turn_rate = 0.0
    wiggle_phase = rng.uniform(0, 2 * np.pi)
    wiggle_rate = rng.uniform(0.45, 0.9)
    for k in range(1, count):
        # Vessels wrap round the heart (a steady curl); thin distal ones are also tortuous.
        thin = 1.0 / max(radius / scale, 0.6)
        turn_rate = 0.85 * turn_rate + rng.normal(0.0, 0.006 + 0.012 * thin) + curl * 0.0015
        wiggle = 0.09 * max(thin - 0.5, 0.0) ** 1.5 * np.sin(wiggle_phase + k * wiggle_rate)
        heading += turn_rate + wiggle
        point = points[-1] + step * np.array([np.cos(heading), np.sin(heading)])
        if not (low <= point[0] <= high and low <= point[1] <= high):
            break
        points.append(point)
        radius = max(0.8 * scale, radius * (1.0 - 1.0 / count))
        radii.append(radius)
    radii = np.asarray(radii, dtype=np.float32)
    # Real lumens are not smooth tubes: slow calibre changes and, now and then, a stenosis.
    if len(radii) > 8:
        calibre = np.cumsum(rng.normal(0, 1, len(radii)))
        calibre = np.convolve(calibre - calibre.mean(), np.ones(9) / 9, mode="same")
        radii = radii * (1.0 + 0.1 * calibre / (np.abs(calibre).max() + 1e-6))
        if rng.uniform() < 0.25:
            centre, width = rng.uniform(0.2, 0.8) * len(radii), rng.uniform(2, 5)
            dip = np.exp(-0.5 * ((np.arange(len(radii)) - centre) / width) ** 2)
            radii = radii * (1.0 - rng.uniform(0.3, 0.6) * dip)
    return np.asarray(points, dtype=np.float32), np.maximum(radii, 0.4 * scale).astype(np.float32)


def grow_tree(rng: np.random.Generator, size: int, ostium: tuple[float, float],
              main_headings: list[float], margin: float) -> list[Segment]:
    scale = size / 512.0
    bounds = (margin, size - margin)
    segments: list[Segment] = []
    start, parent, offset = np.asarray(ostium, dtype=np.float32), None, 0.0
    root_radius = rng.uniform(4.3, 5.8) * scale
    if len(main_headings) > 1:
        # A short left main stem before it divides.
        points, radii = _grow(rng, start, float(np.mean(main_headings)), root_radius * 1.1,
                              rng.uniform(15, 40) * scale, bounds, scale, curl=0.0)
        steps = np.hypot(*np.diff(points, axis=0).T)
        distance = np.concatenate([[0.0], np.cumsum(steps)]).astype(np.float32)
        segments.append(Segment(points, radii, distance, None, 0))
        start, parent, offset = points[-1], 0, float(distance[-1])
    pending = [(start, heading, root_radius, rng.uniform(340, 480) * scale, parent, 0, offset)
               for heading in main_headings]
    while pending:
        start, heading, radius, length, parent, depth, offset = pending.pop(0)
        points, radii = _grow(rng, start, heading, radius, length, bounds, scale, curl=rng.normal(0, 1))
        if len(points) < 4:
            continue
        steps = np.hypot(*np.diff(points, axis=0).T)
        distance = offset + np.concatenate([[0.0], np.cumsum(steps)]).astype(np.float32)
        index = len(segments)
        segments.append(Segment(points, radii, distance, parent, depth))
        if parent is not None:
            segments[parent].children.append(index)
        if depth >= 4 or len(segments) > 110:
            continue
        # Side branches leave at acute angles, alternating sides, spaced along the vessel.
        position = int(rng.integers(6, 15))
        side = rng.choice([-1.0, 1.0])
        while position < len(points) - 6:
            direction = points[position + 1] - points[position - 1]
            local_heading = float(np.arctan2(direction[1], direction[0]))
            branch_radius = max(float(radii[position]) * rng.uniform(0.4, 0.75), 0.8 * scale)
            if branch_radius >= 0.8 * scale:
                pending.append((points[position], local_heading + side * rng.uniform(0.5, 1.1), branch_radius,
                                float(length * rng.uniform(0.3, 0.6)), index, depth + 1, float(distance[position])))
            side = -side
            position += int(rng.integers(10, 28) * (1 + 0.5 * depth))
    return segments


def render_tree(segments: list[Segment], size: int) -> tuple[np.ndarray, np.ndarray]:
    """Projected thickness (anti-aliased by supersampling) and distance-along-tree maps."""
    big = size * _SUPERSAMPLE
    thickness = np.zeros((big, big), np.float32)
    distance = np.full((size, size), np.inf, np.float32)
    pieces = []
    for segment in segments:
        for k in range(len(segment.points) - 1):
            radius = float(0.5 * (segment.radii[k] + segment.radii[k + 1]))
            pieces.append((radius, segment.points[k], segment.points[k + 1], float(segment.distance[k])))
    # Thin first, so wide parents overwrite their branches at the junctions.
    pieces.sort(key=lambda piece: piece[0])
    for radius, a, b, along in pieces:
        pa = tuple(int(round(v * _SUPERSAMPLE)) for v in a)
        pb = tuple(int(round(v * _SUPERSAMPLE)) for v in b)
        width = max(1, int(round(2 * radius * _SUPERSAMPLE)))
        # Outer band then a denser core: a round vessel projects thicker at its axis.
        cv2.line(thickness, pa, pb, 1.4 * radius, width)
        cv2.line(thickness, pa, pb, 2.0 * radius, max(1, width // 2))
        cv2.line(distance, tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b),
                 along, max(1, int(round(2 * radius)) + 1))
    thickness = cv2.resize(thickness, (size, size), interpolation=cv2.INTER_AREA)
    thickness = cv2.GaussianBlur(thickness, (0, 0), 0.6)
    return thickness, distance


def build_tree(rng: np.random.Generator, size: int, ostium: tuple[float, float],
               main_headings: list[float], margin: float) -> VesselTree:
    segments = grow_tree(rng, size, ostium, main_headings, margin)
    thickness, distance = render_tree(segments, size)
    return VesselTree(segments, thickness, distance)


def crossing_vessel(rng: np.random.Generator, segments: list[Segment], near: np.ndarray,
                    avoid: set[int], size: int) -> Segment | None:
    """A branch from elsewhere in the tree whose course passes over ``near`` (where the target
    lies): in projection, vessels cross the one the device is in."""
    scale = size / 512.0
    near = np.asarray(near, np.float32)
    options = []
    for index, segment in enumerate(segments):
        if index in avoid:
            continue
        distance = np.hypot(*(segment.points - near).T)
        for k in np.flatnonzero((distance > 40 * scale) & (distance < 160 * scale))[::4]:
            options.append((index, int(k)))
    if not options:
        return None
    index, k = options[int(rng.integers(len(options)))]
    parent = segments[index]
    start = parent.points[k]
    heading = near - start
    length = float(np.hypot(*heading))
    beyond = near + heading / max(length, 1e-6) * rng.uniform(30, 90) * scale
    bend = 0.5 * (start + near) + rng.normal(0, 0.15, 2).astype(np.float32) * length
    through = near + rng.normal(0, 1.5, 2).astype(np.float32) * scale
    t = np.linspace(0.0, 1.0, 80)[:, None]
    first = (1 - t) ** 2 * start + 2 * (1 - t) * t * bend + t ** 2 * through
    second = through + t[1:] * (beyond - through)
    points = np.vstack([first, second]).astype(np.float32)
    radius = rng.uniform(1.4, 3.2) * scale
    radii = np.linspace(radius, 0.6 * radius, len(points)).astype(np.float32)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return Segment(points, radii, (parent.distance[k] + along).astype(np.float32), index, parent.depth + 1)


# (peak concentration range, contrast per px scale range) per contrast family
_CONTRAST = {"partial": ((0.25, 0.6), (0.6, 1.0)), "dense": ((0.8, 1.0), (1.0, 1.6))}


@dataclass(frozen=True)
class Bolus:
    """Contrast concentration in [0, 1] as a function of frame and distance along the tree."""

    start_frame: float  # contrast reaches the ostium
    end_frame: float  # injection stops
    speed: float  # px per frame the front and the wash-out travel
    fill_frames: float  # rise time at one place
    wash_frames: float  # fall time at one place
    peak: float
    strength: float = 1.0  # attenuation per px of filled vessel, relative to a standard iodine dilution

    @classmethod
    def random(cls, rng: np.random.Generator, frames: int, frame_time_ms: float, size: int,
               contrast: str = "dense") -> "Bolus":
        """``contrast`` is the family: "none" (plain fluoroscopy), "partial" (a thin or short
        bolus) or "dense". Wash-in and wash-out fall anywhere in the run."""
        per_second = 1000.0 / frame_time_ms
        u = rng.uniform(size=8)  # as many draws whatever the family
        if contrast == "none":
            return cls(start_frame=1e9, end_frame=1e9, speed=1.0, fill_frames=1.0, wash_frames=1.0, peak=0.0)
        (peak_low, peak_high), (strength_low, strength_high) = _CONTRAST[contrast]
        start = (-0.3 + 0.95 * u[0]) * frames
        short = contrast == "partial" and u[7] < 0.4
        duration = (0.5 + 1.0 * u[1] if short else 1.5 + 2.5 * u[1]) * per_second
        return cls(
            start_frame=float(start), end_frame=float(start + duration),
            speed=float((400 + 500 * u[2]) * size / 512 / per_second),
            fill_frames=float((0.1 + 0.15 * u[3]) * per_second),
            wash_frames=float((0.4 + 0.8 * u[4]) * per_second),
            peak=float(peak_low + (peak_high - peak_low) * u[5]),
            strength=float(strength_low + (strength_high - strength_low) * u[6]),
        )

    def concentration(self, frame: int, distance: np.ndarray) -> np.ndarray:
        if self.peak == 0.0:
            return np.zeros_like(distance)
        arrival = self.start_frame + distance / self.speed
        departure = self.end_frame + distance / self.speed
        rise = np.clip((frame - arrival) / self.fill_frames, 0.0, 1.0)
        fall = np.exp(-np.maximum(frame - departure, 0.0) / self.wash_frames)
        return (self.peak * rise * fall).astype(np.float32)

    def injecting(self, frame: int) -> float:
        """How much contrast fills the catheter lumen at ``frame`` (0..1)."""
        if self.peak == 0.0:
            return 0.0
        lead = 0.3 * self.fill_frames * 4
        if self.start_frame - lead <= frame <= self.end_frame:
            return self.peak
        if frame > self.end_frame:
            return float(self.peak * np.exp(-(frame - self.end_frame) / (0.5 * self.wash_frames)))
        return 0.0
