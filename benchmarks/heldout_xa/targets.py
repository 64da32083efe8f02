"""The guiding catheter, the guidewire and the device whose end the annotators box.

The guiding catheter runs from the descending aorta over the arch and down the ascending aorta
into the ostium (or floats just off it); the guidewire leaves its tip and runs down the target
vessel's ``Track``. What moves along the track follows a ``Schedule``: operator pushes and pulls
(smooth steps of a few millimetres) plus the slide a device makes against the vessel with every
beat. The target kinds:

- ``coil_tip``: the wire's distal end, 20-30 mm of dense coil ahead of a fainter shaft,
  often with a shaped (bent) tip;
- ``catheter_end``: the open end of the guiding catheter, its lumen seen between two walls
  (and full of contrast while the operator injects); the wire may come out of it;
- ``balloon_marker``: the distal of the two marker bands of a balloon on the wire;
- ``stent_end``: the distal end of a stent (struts, often end markers), deployed or on its
  balloon;
- ``microcatheter_tip``: the marker band near a microcatheter's end, the wire running on.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from benchmarks.heldout_xa.devices import (Part, Piece, Track, bend_tip, catmull_rom, hollow, solid,
                                           stent_struts)
from benchmarks.heldout_xa.geometry import Heart, MotionState
from benchmarks.heldout_xa.raster import arc_weights

TARGET_KINDS = ("coil_tip", "catheter_end", "balloon_marker", "stent_end", "microcatheter_tip")


@dataclass(frozen=True)
class Schedule:
    """Position along a track (mm) over time: a start, operator moves and a beat-synchronous slide."""

    start: float
    moves: tuple[tuple[float, float, float], ...]  # (time s, duration s, mm)
    slide: float  # mm at full contraction
    low: float
    high: float

    @classmethod
    def random(cls, rng: np.random.Generator, duration_s: float, low: float, high: float, activity: float,
               slide: float) -> "Schedule":
        start = rng.uniform(low + 0.2 * (high - low), high - 0.2 * (high - low)) if high > low else low
        moves = []
        t = rng.uniform(-0.5, 1.0)
        while t < duration_s:
            length = rng.uniform(0.4, 1.6)
            if rng.uniform() < activity:
                moves.append((float(t), float(length), float(rng.choice([-1, 1, 1]) * rng.uniform(2, 12))))
            t += length + rng.exponential(1.2)
        return cls(float(start), tuple(moves), float(slide), float(low), float(high))

    def at(self, time_s: float, contraction: float) -> float:
        position = self.start
        for begin, duration, distance in self.moves:
            progress = np.clip((time_s - begin) / duration, 0.0, 1.0)
            position += distance * progress * progress * (3 - 2 * progress)
        # Reflect off the ends rather than stick to them.
        span = max(self.high - self.low, 1e-6)
        folded = np.mod(position - self.low, 2 * span)
        position = self.low + (folded if folded <= span else 2 * span - folded)
        return float(np.clip(position + self.slide * contraction, self.low, self.high))


@dataclass
class GuideCatheter:
    rest: np.ndarray  # (K, 3) world mm, distal end first
    follow: np.ndarray  # (K,) share of the ostium's motion each point follows
    anchor: tuple[float, float, float]  # the ostium's surface coordinates
    outer: float
    inner: float
    wall_mu: float
    tip_mu: float  # a denser soft tip (0 if none)
    engaged: bool

    def points(self, heart: Heart, state: MotionState, rest: MotionState, chest: np.ndarray,
               count: int | None = None) -> np.ndarray:
        """The catheter's centreline (or its first ``count`` points, distal end first)."""
        points, follow = self.rest[:count], self.follow[:count, None]
        return follow * heart.attached(points, self.anchor, state, rest) + (1 - follow) * (points + chest)

    def parts(self, role: str) -> tuple[Part, Part, Part]:
        return (hollow("guide", self.outer, self.inner, self.wall_mu, role),
                solid("guide_lumen", self.inner, 1.0, "lumen" if role != "target" else "target"),
                hollow("guide_tip", self.outer, self.inner, self.tip_mu, role))


def build_guide(rng: np.random.Generator, heart: Heart, ostium: tuple[float, float], track: Track,
                rest: MotionState, step: float, engaged: bool) -> GuideCatheter:
    theta, phi = ostium
    height = float(track.height[0])
    tip = heart.surface(np.array(theta), np.array(phi), np.array(height), rest)
    ahead = track.axis(heart, np.array([4.0]), rest)[0]
    into = (ahead - tip) / max(np.linalg.norm(ahead - tip), 1e-6)
    if not engaged:  # floating in the sinus, pointing roughly at the ostium
        tip = tip - into * rng.uniform(3, 8) + rng.normal(0, 2, 3)
    cranial = np.array([0.0, -1.0, 0.0])
    right = np.array([-1.0, 0.0, 0.0])
    posterior = np.array([0.0, 0.0, 1.0])
    root = tip - into * rng.uniform(10, 18) + cranial * rng.uniform(4, 12) + right * rng.uniform(0, 10)
    ascending = root + cranial * rng.uniform(45, 70) + right * rng.uniform(0, 12)
    arch = ascending + cranial * rng.uniform(15, 25) - right * rng.uniform(20, 35) + posterior * rng.uniform(15, 30)
    descending = arch - right * rng.uniform(10, 20) + posterior * rng.uniform(10, 25) - cranial * rng.uniform(30, 50)
    control = np.array([tip, tip - into * 6, root, ascending, arch, descending, descending - cranial * 160,
                        descending - cranial * 320])
    rest_points = catmull_rom(control, step)
    distance = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(rest_points, axis=0), axis=1))])
    follow = np.exp(-distance / rng.uniform(35, 70))
    french = rng.choice([6, 7]) if rng.uniform() < 0.8 else 5
    outer = french / 3.0 / 2.0
    return GuideCatheter(rest_points, follow, (theta, phi, height), float(outer), float(outer - rng.uniform(0.12, 0.2)),
                         float(rng.uniform(0.35, 0.8)), float(rng.uniform(0.6, 1.5) if rng.uniform() < 0.5 else 0.0),
                         engaged)


@dataclass
class Guidewire:
    track: Track
    schedule: Schedule  # the tip's position along the track
    coil_mm: float
    radius: float
    shaft_mu: float
    coil_mu: float
    bend_mm: float
    bend_angle: float
    bend_plane: np.ndarray
    step: float

    def points(self, heart: Heart, state: MotionState, time_s: float, lead_in: np.ndarray | None) -> np.ndarray:
        tip = self.schedule.at(time_s, state.contraction)
        s = np.arange(0.0, tip, self.step)
        s = np.append(s, tip)
        points = self.track.wire(heart, s, state)
        if lead_in is not None:  # from a floating catheter's tip to the ostium
            bridge = np.linspace(lead_in, points[0], max(int(np.linalg.norm(points[0] - lead_in) / self.step), 2))
            points = np.vstack([bridge[:-1], points])
        return bend_tip(points, self.bend_mm, self.bend_angle, self.bend_plane)

    def split(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shaft and coil samples of a wire's points."""
        steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
        from_tip = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
        cut = int(np.searchsorted(-from_tip, -self.coil_mm))
        return points[: cut + 1], points[cut:]


def random_wire(rng: np.random.Generator, track: Track, duration_s: float, step: float, low: float, high: float,
                activity: float) -> Guidewire:
    coil = rng.uniform(20, 30)
    bend = rng.uniform(0, 1) < 0.7
    return Guidewire(
        track=track,
        schedule=Schedule.random(rng, duration_s, max(low, coil + 5), max(high, coil + 6), activity, rng.uniform(0.3, 2.0)),
        coil_mm=float(coil), radius=0.178, shaft_mu=float(rng.uniform(0.6, 1.3)), coil_mu=float(rng.uniform(2.5, 4.5)),
        bend_mm=float(rng.uniform(1.5, 4.0)), bend_angle=float(rng.uniform(0.35, 1.2) if bend else 0.0),
        bend_plane=rng.normal(0, 1, 3), step=step,
    )


@dataclass
class TargetDevice:
    """The device the target belongs to, carried on the wire (balloon, stent, microcatheter)."""

    kind: str
    schedule: Schedule  # position of its distal end along the track
    length: float
    marker_mu: float
    body_mu: float
    radius: float  # stent radius or balloon/microcatheter outer radius
    rings: int = 0
    crowns: int = 0
    amplitude: float = 0.0
    twist: float = 0.0
    strut_mu: float = 0.0
    end_markers: bool = False
    on_balloon: bool = False
    inflation: tuple[float, float] | None = None  # seconds
    extras: dict = field(default_factory=dict)


def random_carrier(rng: np.random.Generator, kind: str, track: Track, duration_s: float, low: float,
                   high: float) -> TargetDevice:
    moving = rng.uniform(0.1, 0.5)
    if kind == "balloon_marker":
        length = rng.uniform(10, 30)
        schedule = Schedule.random(rng, duration_s, max(low, length + 8), high, moving, rng.uniform(0.2, 1.2))
        inflate = None
        if rng.uniform() < 0.3:
            start = rng.uniform(0.2, 0.7) * duration_s
            inflate = (float(start), float(start + rng.uniform(1.0, 4.0)))
        return TargetDevice(kind, schedule, float(length), float(rng.uniform(4.0, 7.0)), float(rng.uniform(0.1, 0.3)),
                            0.45, inflation=inflate)
    if kind == "stent_end":
        length = rng.uniform(12, 30)
        on_balloon = rng.uniform() < 0.4
        activity = moving if on_balloon else 0.0
        schedule = Schedule.random(rng, duration_s, max(low, length + 8), high, activity, rng.uniform(0.1, 0.8))
        radius = 0.55 if on_balloon else float(np.clip(track.radius_at(schedule.start) * 1.05, 1.1, 2.2))
        return TargetDevice(kind, schedule, float(length), float(rng.uniform(6, 10)), float(rng.uniform(0.1, 0.3)),
                            radius, rings=int(length / rng.uniform(1.0, 1.5)), crowns=int(rng.integers(6, 10)),
                            amplitude=float(rng.uniform(0.5, 0.9)), twist=float(rng.uniform(0, 0.6)),
                            strut_mu=float(rng.uniform(4.0, 9.0) * (1.6 if on_balloon else 1.0)),
                            end_markers=bool(rng.uniform() < 0.5), on_balloon=on_balloon)
    length = 0.0
    schedule = Schedule.random(rng, duration_s, max(low, 15.0), high, moving, rng.uniform(0.2, 1.2))
    return TargetDevice("microcatheter_tip", schedule, length, float(rng.uniform(4.5, 8.0)), float(rng.uniform(0.25, 0.6)),
                        float(rng.uniform(0.40, 0.47)))


def carrier_target(device: TargetDevice, wire: Guidewire, heart: Heart, state: MotionState, time_s: float
                   ) -> np.ndarray:
    """Where the target of a balloon, stent or microcatheter is (what ``carrier_pieces`` returns)."""
    distal = min(device.schedule.at(time_s, state.contraction), wire.schedule.at(time_s, state.contraction) - 3.0)
    if device.kind == "balloon_marker":
        return wire.track.wire(heart, np.array([distal]), state)[0]
    if device.kind == "stent_end":
        return wire.track.axis(heart, np.array([distal]), state)[0]
    return wire.track.wire(heart, np.array([distal - 0.8]), state)[0]


def carrier_pieces(device: TargetDevice, wire: Guidewire, heart: Heart, state: MotionState, time_s: float,
                   balloon_contrast: float) -> tuple[list[Piece], np.ndarray, list[tuple[str, np.ndarray]]]:
    """Pieces of a balloon, stent or microcatheter; the target point; and its look-alike points."""
    track, step = wire.track, wire.step
    distal = device.schedule.at(time_s, state.contraction)
    distal = min(distal, wire.schedule.at(time_s, state.contraction) - 3.0)
    pieces: list[Piece] = []
    alike: list[tuple[str, np.ndarray]] = []

    def along(begin: float, end: float, axis: bool = False) -> np.ndarray:
        s = np.linspace(begin, end, max(int((end - begin) / step) + 1, 2))
        return track.axis(heart, s, state) if axis else track.wire(heart, s, state)

    def band(centre: float, half: float, role: str, mu: float, name: str, outer: float = 0.45) -> np.ndarray:
        points = along(centre - half, centre + half)
        pieces.append(Piece(hollow(name, outer, 0.2, mu, role), points, arc_weights(points)))
        return track.wire(heart, np.array([centre]), state)[0]

    if device.kind == "balloon_marker":
        proximal = distal - device.length
        shaft = along(0.0, proximal)
        pieces.append(Piece(hollow("balloon_shaft", 0.45, 0.3, device.body_mu, "carrier"), shaft, arc_weights(shaft)))
        body = along(proximal, distal + 3.0)
        inflated = device.inflation is not None and device.inflation[0] <= time_s <= device.inflation[1]
        if inflated:
            radius = float(np.clip(track.radius_at(distal) * 1.1, 1.0, 2.2))
            pieces.append(Piece(solid("balloon_inflated", radius, 0.35 * balloon_contrast + 0.02, "carrier"), body,
                                arc_weights(body)))
        else:
            pieces.append(Piece(solid("balloon_folded", 0.5, device.body_mu * 0.8, "carrier"), body, arc_weights(body)))
        target = band(distal, 0.5, "target", device.marker_mu, "marker_distal")
        alike.append(("proximal_marker", band(proximal, 0.5, "carrier", device.marker_mu, "marker_proximal")))
        return pieces, target, alike

    if device.kind == "stent_end":
        begin = distal - device.length
        axis = along(begin, distal, axis=True)
        tips, strut_points, strut_weights = stent_struts(axis, device.radius, max(device.rings, 3), device.crowns,
                                                         device.amplitude, step, device.twist)
        pieces.append(Piece(solid("stent_strut", 0.045, device.strut_mu, "target"), strut_points, strut_weights))
        if device.end_markers:
            for tip in tips:
                pieces.append(Piece(solid("stent_marker", 0.22, 8.0, "target"), tip[None], np.array([0.5])))
        if device.on_balloon:
            shaft = along(0.0, begin - 1.0)
            pieces.append(Piece(hollow("balloon_shaft", 0.45, 0.3, device.body_mu, "carrier"), shaft, arc_weights(shaft)))
            band(distal - 0.3, 0.5, "target", device.marker_mu, "balloon_marker")  # marks the stent's end
            alike.append(("proximal_marker", band(begin + 0.3, 0.5, "carrier", device.marker_mu, "balloon_marker")))
        else:
            alike.append(("stent_proximal_end", track.axis(heart, np.array([begin]), state)[0]))
        target = track.axis(heart, np.array([distal]), state)[0]
        return pieces, target, alike

    body = along(0.0, distal)
    pieces.append(Piece(hollow("microcatheter", device.radius, device.radius - 0.15, device.body_mu, "carrier"), body,
                        arc_weights(body)))
    target = band(distal - 0.8, 0.35, "target", device.marker_mu, "microcatheter_marker", outer=device.radius + 0.02)
    return pieces, target, alike
