"""Things in the field that a tracker may take for the target.

Each look-alike gives its pieces for a frame and the points a tracker could lock onto
(recorded per frame in the ground truth as ``distractors``):

- ``other_wire``: a second (buddy) guidewire with its own coil tip in another branch;
- ``sternal_wires``: twisted steel loops round the sternum, dense, on the chest wall;
- ``ecg``: skin electrodes (a faint pad round a dense snap) with their lead wires;
- ``clips``: titanium surgical clips, on the heart (grafts) or in the chest;
- ``second_catheter``: a pigtail catheter curled in the left ventricle;
- ``pacing_lead``: a lead from the chest to the right ventricular apex, a dense tip electrode
  and a ring electrode on a coiled conductor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from benchmarks.heldout_xa.devices import Piece, Track, catmull_rom, hollow, solid
from benchmarks.heldout_xa.geometry import Heart, MotionState
from benchmarks.heldout_xa.raster import arc_weights
from benchmarks.heldout_xa.targets import Guidewire


@dataclass
class Lookalike:
    kind: str
    pieces_rest: list[Piece]  # on the chest wall or fixed to a heart anchor
    anchor: tuple[float, float, float] | None  # follows the heart at this surface point
    follow: np.ndarray | None  # per sample of the first piece, share of the heart's motion
    points: list[tuple[str, np.ndarray]]  # named distractor points at rest
    wire: Guidewire | None = None

    def pieces(self, heart: Heart, state: MotionState, rest: MotionState, chest: np.ndarray, time_s: float
               ) -> tuple[list[Piece], list[tuple[str, np.ndarray]]]:
        if self.wire is not None:
            points = self.wire.points(heart, state, time_s, None)
            shaft, coil = self.wire.split(points)
            return ([Piece(solid("wire_shaft", self.wire.radius, self.wire.shaft_mu, "lookalike"), shaft,
                           arc_weights(shaft)),
                     Piece(solid("wire_coil", self.wire.radius, self.wire.coil_mu, "lookalike"), coil, arc_weights(coil))],
                    [("other_wire_tip", points[-1])])
        if self.anchor is None:
            moved = [Piece(p.part, p.points + chest, p.weights) for p in self.pieces_rest]
            return moved, [(name, point + chest) for name, point in self.points]
        moved = []
        for piece in self.pieces_rest:
            anchored = heart.attached(piece.points, self.anchor, state, rest)
            if self.follow is not None and len(self.follow) == len(piece.points):
                share = self.follow[:, None]
                anchored = share * anchored + (1 - share) * (piece.points + chest)
            moved.append(Piece(piece.part, anchored, piece.weights))
        distractors = [(name, heart.attached(point[None], self.anchor, state, rest)[0]) for name, point in self.points]
        return moved, distractors


def _sternal_wires(rng, centre: np.ndarray, step: float) -> Lookalike:
    pieces, points = [], []
    x0 = centre[0] + rng.uniform(-25, 25)
    z0 = centre[2] - rng.uniform(55, 80)  # anterior chest wall
    y_first = centre[1] - rng.uniform(40, 80)
    for k in range(int(rng.integers(2, 6))):
        y = y_first + k * rng.uniform(18, 28)
        angle = np.linspace(0, 2 * np.pi, 80)
        loop = np.stack([x0 + rng.uniform(12, 18) * np.cos(angle), y + rng.uniform(-2, 2) * np.sin(angle),
                         z0 + rng.uniform(4, 8) * np.sin(angle)], axis=1)
        side = rng.choice([-1, 1])
        knot_t = np.linspace(0, 6 * np.pi, 60)
        knot = np.stack([x0 + side * (14 + np.linspace(0, rng.uniform(5, 9), 60)), y + 1.2 * np.cos(knot_t),
                         z0 + 1.2 * np.sin(knot_t)], axis=1)
        for curve in (loop, knot):
            dense = catmull_rom(curve, step)
            pieces.append(Piece(solid("sternal_wire", 0.45, rng.uniform(1.5, 2.5), "lookalike"), dense, arc_weights(dense)))
        points.append(("sternal_knot", knot[-1]))
    return Lookalike("sternal_wires", pieces, None, None, points)


def _ecg(rng, centre: np.ndarray, step: float, half_field_mm: float) -> Lookalike:
    pieces, points = [], []
    for _ in range(int(rng.integers(1, 4))):
        spot = centre + np.array([rng.uniform(-1, 1) * half_field_mm, rng.uniform(-1, 1) * half_field_mm,
                                  -rng.uniform(70, 110)])
        pieces.append(Piece(solid("ecg_pad", rng.uniform(10, 16), 0.03, "lookalike"), spot[None], np.array([1.0])))
        pieces.append(Piece(hollow("ecg_snap", rng.uniform(2.0, 2.8), 1.2, rng.uniform(1.2, 2.2), "lookalike"),
                            spot[None], np.array([2.5])))
        pieces.append(Piece(solid("ecg_stud", 1.0, 2.0, "lookalike"), spot[None], np.array([2.0])))
        heading = rng.uniform(0, 2 * np.pi)
        control = [spot]
        for _ in range(6):
            heading += rng.normal(0, 0.5)
            control.append(control[-1] + 45 * np.array([np.cos(heading), np.sin(heading), 0.0]))
        lead = catmull_rom(np.asarray(control), step)
        pieces.append(Piece(hollow("ecg_lead", 0.8, 0.2, 0.08, "lookalike"), lead, arc_weights(lead)))
        pieces.append(Piece(solid("ecg_lead_core", 0.15, 1.5, "lookalike"), lead, arc_weights(lead)))
        points.append(("ecg_snap", spot))
    return Lookalike("ecg", pieces, None, None, points)


def _clips(rng, heart: Heart, rest: MotionState, step: float) -> Lookalike:
    pieces, points = [], []
    theta, phi = rng.uniform(0.3, 0.8) * np.pi, rng.uniform(-np.pi, np.pi)
    anchor = (float(theta), float(phi), 3.0)
    for _ in range(int(rng.integers(2, 6))):
        theta += rng.uniform(-0.15, 0.15)
        phi += rng.uniform(-0.3, 0.3)
        base = heart.surface(np.array(theta), np.array(phi), np.array(3.0), rest)
        direction = rng.normal(0, 1, 3)
        direction /= np.linalg.norm(direction)
        spread = np.cross(direction, rng.normal(0, 1, 3))
        spread /= np.linalg.norm(spread)
        length = rng.uniform(5, 8)
        for sign in (-1, 1):  # the two jaws of a V-shaped clip
            jaw = np.linspace(base, base + direction * length + sign * spread * 1.2, max(int(length / step), 3))
            pieces.append(Piece(solid("clip", 0.35, rng.uniform(0.8, 1.4), "lookalike"), jaw, arc_weights(jaw)))
        points.append(("clip", base))
    return Lookalike("clips", pieces, anchor, None, points)


def _pigtail(rng, heart: Heart, rest: MotionState, step: float) -> Lookalike:
    apex = (float(rng.uniform(0.15, 0.3) * np.pi), float(rng.uniform(-np.pi, np.pi)), -float(rng.uniform(15, 25)))
    curl_centre = heart.surface(np.array(apex[0]), np.array(apex[1]), np.array(apex[2]), rest)
    radius = rng.uniform(5, 8)
    turn = np.linspace(0, 2 * np.pi * 1.2, 60)
    axis_a, axis_b = np.linalg.qr(rng.normal(0, 1, (3, 2)))[0].T
    curl = curl_centre + radius * (np.cos(turn)[:, None] * axis_a + np.sin(turn)[:, None] * axis_b)
    top = curl[0] + np.array([rng.uniform(-20, 20), -rng.uniform(60, 90), rng.uniform(-10, 10)])
    body = catmull_rom(np.vstack([curl[::-1], top, top + np.array([10, -150, 20])]), step)
    distance = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(body, axis=0), axis=1))])
    follow = np.exp(-np.maximum(distance - distance[len(curl) * 2 // 3], 0) / 40.0)
    french = rng.choice([4, 5, 6])
    piece = Piece(hollow("pigtail", french / 6.0, french / 6.0 - 0.15, rng.uniform(0.4, 0.8), "lookalike"), body,
                  arc_weights(body))
    return Lookalike("second_catheter", [piece], apex, follow, [("pigtail_end", body[0])])


def _pacing_lead(rng, heart: Heart, rest: MotionState, step: float) -> Lookalike:
    apex = (float(rng.uniform(0.1, 0.25) * np.pi), float(rng.uniform(-np.pi, np.pi)), -float(rng.uniform(5, 12)))
    tip = heart.surface(np.array(apex[0]), np.array(apex[1]), np.array(apex[2]), rest)
    atrium = tip + np.array([-rng.uniform(30, 60), -rng.uniform(40, 70), rng.uniform(-10, 10)])
    vein = atrium + np.array([-rng.uniform(0, 20), -rng.uniform(80, 120), rng.uniform(-20, 0)])
    body = catmull_rom(np.array([tip, tip + (atrium - tip) * 0.3 + rng.normal(0, 8, 3), atrium, vein,
                                 vein + np.array([30, -100, 0])]), step)
    distance = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(body, axis=0), axis=1))])
    follow = np.exp(-distance / rng.uniform(40, 80))
    ring_at = int(np.searchsorted(distance, rng.uniform(10, 16)))
    ring_points = body[max(ring_at - 6, 0):ring_at + 6]
    tip_points = body[:max(int(2.0 / step), 2)]
    pieces = [Piece(hollow("lead_body", 0.95, 0.4, 0.12, "lookalike"), body, arc_weights(body)),
              Piece(solid("lead_coil", 0.35, 1.6, "lookalike"), body, arc_weights(body))]
    extra = [Piece(solid("lead_tip", 0.95, rng.uniform(3, 5), "lookalike"), tip_points, arc_weights(tip_points)),
             Piece(solid("lead_ring", 1.0, rng.uniform(2, 4), "lookalike"), ring_points, arc_weights(ring_points))]
    # The tip and ring electrodes sit near the anchored end: they follow the heart fully.
    return Lookalike("pacing_lead", pieces + extra, apex, follow, [("lead_tip", tip), ("lead_ring", body[ring_at])])


def build_lookalikes(rng: np.random.Generator, kinds: list[str], heart: Heart, rest: MotionState,
                     other_track: Track | None, duration_s: float, step: float, half_field_mm: float
                     ) -> list[Lookalike]:
    from benchmarks.heldout_xa.targets import random_wire

    made = []
    for kind in kinds:
        if kind == "other_wire" and other_track is not None:
            wire = random_wire(rng, other_track, duration_s, step, 30.0, other_track.length - 5.0, 0.2)
            made.append(Lookalike("other_wire", [], None, None, [], wire))
        elif kind == "sternal_wires":
            made.append(_sternal_wires(rng, heart.center, step))
        elif kind == "ecg":
            made.append(_ecg(rng, heart.center, step, half_field_mm))
        elif kind == "clips":
            made.append(_clips(rng, heart, rest, step))
        elif kind == "second_catheter":
            made.append(_pigtail(rng, heart, rest, step))
        elif kind == "pacing_lead":
            made.append(_pacing_lead(rng, heart, rest, step))
    return made
