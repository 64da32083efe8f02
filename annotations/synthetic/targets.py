"""Devices that ride the guidewire: a balloon, a stent on its balloon, a microcatheter.

Each is placed by the arc length of its distal marker along the wire's reference path,
which follows its own advance-pause-retract schedule and always stops short of the
wire's coil, so the wire and its coil go on beyond the device. What a reader boxes:

- balloon_marker: two short dense marker bands 8-30 mm apart on the balloon catheter,
  a faint deflated body between them, or a wide dense one while it is inflated with
  contrast; the distal marker is the target, the proximal one its look-alike.
- stent_marker: the same markers with a faint strut mesh between, crimped on the
  balloon or already deployed (wider).
- microcatheter_tip: a thin tube along the wire ending in one marker band.

Sizes are drawn in millimetres and turned into pixels with the run's spacing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from annotations.synthetic.devices import InsertionSchedule, Path, Stroke

TARGETS = ("wire_tip", "catheter_end", "balloon_marker", "stent_marker", "microcatheter_tip")
RIDERS = ("balloon_marker", "stent_marker", "microcatheter_tip")


@dataclass(frozen=True)
class RidingDevice:
    kind: str
    distal: np.ndarray  # (N,) arc length of the distal marker along the wire's reference path, px
    marker_length: float
    marker_width: float
    marker_density: float
    spacing: float  # distal to proximal marker, px (0: a single marker)
    shaft_width: float
    shaft_density: float
    body_width: float  # the deflated balloon, or the tube itself for a microcatheter
    body_density: float
    inflated_width: float
    inflated_density: float
    inflation: np.ndarray  # (N,) 0 deflated .. 1 fully inflated with contrast
    mesh_width: float  # stent struts' span (0 without a stent)
    mesh_density: float
    mesh_period: float
    tip_length: float  # the tapered tip beyond the distal marker

    @property
    def markers(self) -> int:
        return 2 if self.spacing > 0 else 1

    def proximal(self, frame: int) -> float:
        return float(self.distal[frame]) - self.spacing

    def strokes(self, wire: Path, frame: int, move) -> list[Stroke]:
        """The device at ``frame``; ``move`` maps reference points to this frame's."""
        distal = float(self.distal[frame])
        half = self.marker_length / 2
        proximal = distal - self.spacing
        strokes = []
        if self.kind == "microcatheter_tip":
            strokes.append(Stroke(move(wire.segment(0.0, distal)), self.body_width, self.body_density))
        else:
            strokes.append(Stroke(move(wire.segment(0.0, proximal - half)), self.shaft_width, self.shaft_density))
            body = move(wire.segment(proximal - half, distal + half))
            inflation = float(self.inflation[frame])
            width = self.body_width + inflation * (self.inflated_width - self.body_width)
            strokes.append(Stroke(body, width, self.body_density + inflation * self.inflated_density))
            if inflation > 0.05:  # a round balloon projects denser along its axis
                strokes.append(Stroke(body, width * 0.5, 0.4 * inflation * self.inflated_density, add=True))
            if self.mesh_width > 0:
                strokes.extend(_struts(body, self.mesh_width + inflation * 0.3 * self.inflated_width,
                                       self.mesh_density, self.mesh_period))
            strokes.append(Stroke(move(wire.segment(distal + half, distal + half + self.tip_length)),
                                  self.shaft_width * 0.8, self.shaft_density))
        for centre in ([distal] if self.markers == 1 else [distal, proximal]):
            band = move(wire.segment(centre - half, centre + half))
            strokes.append(Stroke(band, self.marker_width, self.marker_density, add=True))
        return strokes


def _struts(centreline: np.ndarray, width: float, density: float, period: float) -> list[Stroke]:
    """A stent's mesh as seen from the side: zigzag struts criss-crossing between its edges."""
    if len(centreline) < 3:
        return []
    path = Path.of(centreline)
    s = np.arange(0.0, path.length, 0.7)
    if len(s) < 3:
        return []
    points = np.stack([np.interp(s, path.along, path.points[:, 0]), np.interp(s, path.along, path.points[:, 1])], 1)
    tangent = np.gradient(points, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-6)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    strokes = []
    for phase in (0.0, 2.1, 4.2):
        # A triangle wave: straight struts meeting at crowns, as laser-cut stents look.
        wave = 2.0 / np.pi * np.arcsin(np.sin(2 * np.pi * s / period + phase))
        strokes.append(Stroke((points + normal * (0.5 * width * wave)[:, None]).astype(np.float32), 1.0, density))
    return strokes


def _inflation(rng: np.random.Generator, frames: int, frame_time_ms: float) -> np.ndarray:
    """Most runs show the balloon deflated; some inflate it for a few seconds."""
    inflation = np.zeros(frames, np.float32)
    if rng.uniform() >= 0.35:
        return inflation
    per_second = 1000.0 / frame_time_ms
    start = rng.uniform(-0.3, 0.7) * frames
    hold = rng.uniform(1.0, 5.0) * per_second
    ramp = rng.uniform(0.3, 0.8) * per_second
    t = np.arange(frames, dtype=np.float32)
    rise = np.clip((t - start) / ramp, 0.0, 1.0)
    fall = np.clip(1.0 - (t - start - hold) / ramp, 0.0, 1.0)
    return (rise * fall).astype(np.float32)


def riding_device(rng: np.random.Generator, kind: str, wire_length: np.ndarray, start: float,
                  beyond: tuple[float, float], frames: int, frame_time_ms: float, pixel_spacing_mm: float,
                  scale: float) -> RidingDevice:
    """``kind`` on a wire inserted ``wire_length`` px per frame; its distal marker stays between
    ``beyond`` = (at least, preferably) px short of the wire's end, and beyond ``start`` (where the
    wire leaves the catheter)."""
    mm = 1.0 / pixel_spacing_mm
    marker_length = rng.uniform(0.8, 1.6) * mm
    spacing = 0.0 if kind == "microcatheter_tip" else rng.uniform(8.0, 30.0) * mm
    # A short vessel leaves little room: the balloon is shorter, and sits nearer the coil, than drawn.
    least, wanted = beyond
    room = float(np.min(wire_length)) - start - 5 * scale - marker_length
    shortest = 0.0 if kind == "microcatheter_tip" else 5.0 * mm
    spacing = float(np.clip(spacing, shortest, max(shortest, room - least)))
    beyond_px = float(np.clip(wanted, least, max(least, room - spacing)))
    lowest = start + spacing + marker_length
    highest = max(float(np.min(wire_length)) - beyond_px, lowest + 1.0)
    distal = InsertionSchedule.random(rng, frames, frame_time_ms, lowest, highest, scale, speed=0.6).lengths
    distal = np.clip(distal, lowest, np.maximum(wire_length - beyond_px, lowest)).astype(np.float32)
    tube = rng.uniform(0.6, 1.0) * mm
    deployed = kind == "stent_marker" and rng.uniform() < 0.3
    return RidingDevice(
        kind=kind, distal=distal, marker_length=float(marker_length),
        marker_width=float(max(tube + rng.uniform(0.1, 0.4) * mm, 2.0 * scale)),
        marker_density=float(rng.uniform(0.4, 1.0)),
        spacing=spacing, shaft_width=float(max(tube, 1.5 * scale)), shaft_density=float(rng.uniform(0.05, 0.16)),
        body_width=float(max(tube, 1.5 * scale) if kind == "microcatheter_tip" else rng.uniform(0.9, 1.4) * mm),
        body_density=float(rng.uniform(0.05, 0.15) if kind == "microcatheter_tip" else rng.uniform(0.03, 0.12)),
        inflated_width=float(rng.uniform(2.0, 4.0) * mm), inflated_density=float(rng.uniform(0.2, 0.6)),
        inflation=(np.zeros(frames, np.float32) if kind == "microcatheter_tip" or deployed
                   else _inflation(rng, frames, frame_time_ms)),
        mesh_width=float((rng.uniform(2.5, 4.0) if deployed else rng.uniform(1.1, 1.6)) * mm) if kind == "stent_marker" else 0.0,
        mesh_density=float(rng.uniform(0.06, 0.2)),
        mesh_period=float(rng.uniform(0.8, 1.8) * mm),
        tip_length=float(rng.uniform(2.0, 5.0) * mm),
    )
