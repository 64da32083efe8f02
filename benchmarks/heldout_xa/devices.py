"""Interventional devices and the metal and plastic that look like them, as 3-D tube parts.

Every device is a set of parts, each a centreline in millimetres with a cross-section: discs of
(radius, attenuation per mm), a hollow tube being its outer disc at the wall's attenuation and
its inner disc at (lumen - wall). Parts inside a vessel follow a ``Track``: the vessel's course
on the heart's surface, straightened the way a wire under tension cuts the corners of its lumen,
so they move, turn and foreshorten with the heart. The guiding catheter's distal end is carried
by the ostium, its shaft by the breath. The chest's metal (sternal wires, ECG electrodes and
leads) rides on the chest wall; a pacing lead runs from the chest into the right ventricle.

Nominal values (6F guide 2.0 mm wide, 0.014-inch wire, platinum coils and marker bands much
denser than the steel shaft, cobalt-chromium struts 80-100 um) come from device data sheets;
attenuation per mm is effective (at 60-80 kVp, with the scatter and beam hardening folded in).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from benchmarks.heldout_xa.coronary import surface_metric
from benchmarks.heldout_xa.geometry import Heart, MotionState, rotation_about


@dataclass(frozen=True)
class Part:
    name: str
    rings: tuple[tuple[float, float], ...]  # (radius mm, attenuation per mm)
    role: str  # "target", "carrier" (the device the target belongs to), "device", "lookalike", "lumen"


@dataclass
class Piece:
    """One part's samples in one frame."""

    part: Part
    points: np.ndarray  # (M, 3) world mm
    weights: np.ndarray  # (M,) mm of centreline per sample, or a disc's thickness
    end: tuple[np.ndarray, np.ndarray] | None = None  # a cut end: its point and outward direction (mm)


def with_cut_end(part: Part, points: np.ndarray, step: float) -> Piece:
    """A tube that ends flat at ``points[-1]``: the disc convolution would round its end off a
    radius beyond, so the centreline runs on by a radius and the renderer cuts it at the end plane."""
    reach = max(radius for radius, _ in part.rings)
    # The end's direction over its last half millimetre (the last two samples may nearly coincide).
    behind = np.linalg.norm(points - points[-1], axis=1)
    far = np.nonzero(behind >= min(0.5, 0.5 * float(behind.max())))[0]
    direction = points[-1] - points[far[-1] if len(far) else 0]
    direction = direction / max(float(np.linalg.norm(direction)), 1e-9)
    beyond = points[-1] + np.arange(1, int(np.ceil(reach / step)) + 2)[:, None] * step * direction
    extended = np.vstack([points, beyond])
    weights = np.zeros(len(extended))
    steps = np.linalg.norm(np.diff(extended, axis=0), axis=1)
    weights[:-1] += 0.5 * steps
    weights[1:] += 0.5 * steps
    return Piece(part, extended, weights, (points[-1].copy(), direction))


def resample_curve(points: np.ndarray, step: float) -> np.ndarray:
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    count = max(int(lengths[-1] / step) + 1, 2)
    s = np.linspace(0, lengths[-1], count)
    return np.stack([np.interp(s, lengths, points[:, k]) for k in range(points.shape[1])], axis=1)


def catmull_rom(control: np.ndarray, step: float) -> np.ndarray:
    """A smooth curve through ``control`` points, sampled every ``step`` mm."""
    padded = np.vstack([2 * control[0] - control[1], control, 2 * control[-1] - control[-2]])
    pieces = []
    for i in range(1, len(padded) - 2):
        p0, p1, p2, p3 = padded[i - 1:i + 3]
        count = max(int(np.linalg.norm(p2 - p1) / (0.5 * step)), 2)
        t = np.linspace(0, 1, count, endpoint=False)[:, None]
        pieces.append(0.5 * ((2 * p1) + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                             + (-p0 + 3 * p1 - 3 * p2 + p3) * t ** 3))
    pieces.append(control[-1:])
    return resample_curve(np.vstack(pieces), step)


@dataclass(frozen=True)
class Track:
    """A path from the ostium down a vessel and the course a wire takes inside it."""

    along: np.ndarray  # rest arc length, mm from the ostium
    theta: np.ndarray
    phi: np.ndarray
    height: np.ndarray
    radius: np.ndarray
    wire_theta: np.ndarray
    wire_phi: np.ndarray
    wire_height: np.ndarray

    @classmethod
    def along_vessel(cls, rng: np.random.Generator, heart: Heart, path: dict, step_mm: float,
                     wire_radius: float = 0.18) -> "Track":
        sigma = rng.uniform(3.0, 9.0) / step_mm
        theta, phi = path["theta"], path["phi"]
        smooth_theta = gaussian_filter1d(theta, sigma, mode="nearest")
        smooth_phi = gaussian_filter1d(phi, sigma, mode="nearest")
        d_theta = np.array([surface_metric(heart, t, p)[0] for t, p in zip(theta[::20], phi[::20])])
        d_phi = np.array([surface_metric(heart, t, p)[1] for t, p in zip(theta[::20], phi[::20])])
        index = np.arange(len(theta))
        d_theta = np.interp(index, index[::20], d_theta)
        d_phi = np.interp(index, index[::20], d_phi)
        offset_mm = np.hypot((smooth_theta - theta) * d_theta, (smooth_phi - phi) * d_phi)
        room = np.maximum(0.85 * path["radius"] - wire_radius, 0.0)
        factor = np.where(offset_mm > room, room / np.maximum(offset_mm, 1e-9), 1.0)
        wire_theta = theta + (smooth_theta - theta) * factor
        wire_phi = phi + (smooth_phi - phi) * factor
        # The wire lies against the near or the far wall: a depth offset inside the lumen.
        depth = rng.uniform(-0.6, 0.6) * path["radius"]
        return cls(path["along"] - path["along"][0], theta, phi, path["height"], path["radius"], wire_theta, wire_phi,
                   path["height"] + depth)

    @property
    def length(self) -> float:
        return float(self.along[-1])

    def wire(self, heart: Heart, s: np.ndarray, state: MotionState) -> np.ndarray:
        s = np.clip(s, 0, self.length)
        return heart.surface(np.interp(s, self.along, self.wire_theta), np.interp(s, self.along, self.wire_phi),
                             np.interp(s, self.along, self.wire_height), state)

    def axis(self, heart: Heart, s: np.ndarray, state: MotionState) -> np.ndarray:
        s = np.clip(s, 0, self.length)
        return heart.surface(np.interp(s, self.along, self.theta), np.interp(s, self.along, self.phi),
                             np.interp(s, self.along, self.height), state)

    def radius_at(self, s: float) -> float:
        return float(np.interp(s, self.along, self.radius))


def bend_tip(points: np.ndarray, length_mm: float, angle: float, reference: np.ndarray) -> np.ndarray:
    """Curve the last ``length_mm`` of a wire by ``angle`` (a shaped tip), in the plane holding
    ``reference``."""
    if angle == 0 or len(points) < 3:
        return points
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    from_tip = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
    start = int(np.searchsorted(-from_tip, -length_mm))
    start = min(max(start, 1), len(points) - 2)
    pivot = points[start]
    tangent = points[start] - points[start - 1]
    axis = np.cross(tangent, reference)
    if np.linalg.norm(axis) < 1e-9:
        return points
    bent = points.copy()
    total = max(from_tip[start], 1e-6)
    for i in range(start + 1, len(points)):
        fraction = (from_tip[start] - from_tip[i]) / total
        bent[i] = pivot + rotation_about(axis, angle * fraction) @ (points[i] - pivot)
    return bent


# --- parts ------------------------------------------------------------------------------
def hollow(name: str, outer: float, inner: float, mu: float, role: str) -> Part:
    return Part(name, ((outer, mu), (inner, -mu)), role)


def solid(name: str, radius: float, mu: float, role: str) -> Part:
    return Part(name, ((radius, mu),), role)


def stent_struts(axis_points: np.ndarray, radius: float, rings: int, crowns: int, amplitude: float,
                 step: float, twist: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Zig-zag rings round an axis (mm, distal last) with links between neighbouring rings, as
    samples and their arc weights (mm), and the distal ring's crown tips (where end markers sit)."""
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(axis_points, axis=0), axis=1))])
    total = lengths[-1]

    def at(s):
        return np.stack([np.interp(s, lengths, axis_points[:, k]) for k in range(3)], axis=-1)

    tangent = axis_points[-1] - axis_points[0]
    tangent /= max(np.linalg.norm(tangent), 1e-9)
    helper = np.array([0.0, 0.0, 1.0]) if abs(tangent[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n1 = np.cross(tangent, helper)
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(tangent, n1)
    pitch = total / max(rings, 1)
    per_ring = max(int((2 * np.pi * radius + 2 * crowns * amplitude) / step), 24)
    u = np.linspace(0, 1, per_ring, endpoint=False)
    zig = amplitude * (2 * np.abs(np.mod(crowns * u, 1.0) - 0.5))  # triangle wave, crowns at 0 and amplitude
    crest = np.nonzero(np.isclose(np.mod(crowns * u, 1.0), 0.0, atol=0.5 / per_ring * crowns))[0]
    k = np.arange(rings)[:, None]
    psi = 2 * np.pi * u[None, :] + twist * k
    s = k * pitch + (pitch - amplitude) / 2 + zig[None, :]
    rings_xyz = at(s) + radius * (np.cos(psi)[..., None] * n1 + np.sin(psi)[..., None] * n2)  # (rings, per_ring, 3)
    # Each sample of a closed ring stands for half of the steps on either side of it.
    forward = np.linalg.norm(np.roll(rings_xyz, -1, axis=1) - rings_xyz, axis=2)
    ring_weights = 0.5 * (forward + np.roll(forward, 1, axis=1))
    links = crest[:: max(1, len(crest) // 3)]
    ahead = (links + per_ring // (2 * crowns)) % per_ring
    t = np.linspace(0, 1, 6)[None, None, :, None]
    start, end = rings_xyz[:-1, links], rings_xyz[1:, ahead]  # (rings - 1, links, 3)
    link_xyz = start[:, :, None] + t * (end - start)[:, :, None]
    link_weights = np.broadcast_to(np.linalg.norm(end - start, axis=-1)[..., None] / 6, link_xyz.shape[:-1])
    tips = rings_xyz[-1][crest[:: max(1, len(crest) // 2)]][:2]
    points = np.concatenate([rings_xyz.reshape(-1, 3), link_xyz.reshape(-1, 3)])
    return tips, points, np.concatenate([ring_weights.ravel(), link_weights.ravel()])
