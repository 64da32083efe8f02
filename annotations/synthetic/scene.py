"""Everything random about one case, drawn once from its seed and families: the scene.

Separate random streams per aspect (anatomy, tree, motion, wire, bolus, exposure, noise,
identity, target device, clutter, display, catheter) keep a case reproducible and let
one aspect change without reshuffling the others; the families (families.py) are drawn
from streams of their own. The scene knows where the target and its look-alikes are in
every frame without rendering a pixel, which the motion statistics and the boxes use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from annotations.synthetic.anatomy import Anatomy, FieldOfView, build_anatomy
from annotations.synthetic.clutter import Clutter, build_clutter
from annotations.synthetic.detector import DisplayChain
from annotations.synthetic.devices import (Catheter, Guidewire, InsertionSchedule, Path, Stroke, catheter_path,
                                           wire_along_vessel)
from annotations.synthetic.families import FamilyChoice, draw_families
from annotations.synthetic.identity import made_up_patient
from annotations.synthetic.imaging import Exposure
from annotations.synthetic.motion import MotionModel
from annotations.synthetic.targets import RIDERS, RidingDevice, riding_device
from annotations.synthetic.vessels import Bolus, VesselTree, crossing_vessel, grow_tree, render_tree
from annotations.synthetic.visibility import TargetLook

LOOKS = ("dsa", "fluoro")
FRAME_TIMES_MS = {"7.5": 133.3, "10": 100.0, "12.5": 80.0, "15": 66.7, "25": 40.0, "30": 33.3}
_INSIDE_PX = 40.0  # how far back into the catheter the wire is drawn (at 512 px)


@dataclass
class Scene:
    seed: int
    frames: int
    size: int
    families: dict[str, str]
    frame_time_ms: float
    pixel_spacing_mm: float
    box_size: float
    box_proximal_shift: float
    anatomy: Anatomy
    tree: VesselTree
    catheter: Catheter
    wire: Guidewire | None  # absent in some catheter-end runs
    schedule: InsertionSchedule | None  # the wire's inserted length
    rider: RidingDevice | None  # a balloon, stent or microcatheter on the wire
    clutter: Clutter
    motion: MotionModel
    bolus: Bolus
    exposure: Exposure
    display: DisplayChain
    field_of_view: FieldOfView
    dsa_residual: float
    noise_rng: np.random.Generator
    patient: dict[str, str]
    acquisition: dict

    @property
    def look(self) -> str:
        return self.families["look"]

    @property
    def target(self) -> str:
        return self.families["target"]

    # --- where things are, in the heart's reference frame and moved ---
    def reference_wire(self, frame: int) -> np.ndarray | None:
        if self.wire is None:
            return None
        return self.wire.reference_points(float(self.schedule.lengths[frame]))

    def target_reference(self, frame: int) -> np.ndarray:
        if self.target == "catheter_end":
            return self.catheter.points(frame)[0]
        if self.rider is not None:
            return self.wire.reference.point_at(float(self.rider.distal[frame]))
        return self.reference_wire(frame)[-1]

    def move(self, frame: int, points: np.ndarray) -> np.ndarray:
        return self.motion.move_points(frame, points)

    def target_point(self, frame: int) -> np.ndarray:
        return self.move(frame, self.target_reference(frame)[None])[0]

    def target_trajectory(self) -> np.ndarray:
        return np.stack([self.target_point(f) for f in range(self.frames)])

    tip = target_point
    tip_trajectory = target_trajectory

    def coil_end(self, frame: int) -> np.ndarray | None:
        """The radiopaque coil's proximal end: the wire tip's closest look-alike on the wire itself."""
        if self.wire is None:
            return None
        inserted = float(self.schedule.lengths[frame])
        point = self.wire.reference_points(max(inserted - self.wire.tip_segment, 1.0))[-1]
        return self.move(frame, point[None])[0]

    def target_direction(self, frame: int) -> np.ndarray:
        """Unit vector from the target back along its device (the box leans that way)."""
        if self.target == "catheter_end":
            path = self.catheter.path
            start = float(self.catheter.engagement[frame])
            back, end = path.point_at(start + 4.0), path.point_at(start)
        elif self.rider is not None:
            distal = float(self.rider.distal[frame])
            back, end = self.wire.reference.point_at(distal - 4.0), self.wire.reference.point_at(distal)
        else:
            inserted = float(self.schedule.lengths[frame])
            back = self.wire.reference_points(max(inserted - 4.0, 1.0))[-1]
            end = self.wire.reference_points(inserted)[-1]
        moved = self.move(frame, np.stack([back, end]))
        vector = moved[0] - moved[1]
        return vector / max(float(np.linalg.norm(vector)), 1e-6)

    def target_look(self, frame: int, lumen_contrast: float) -> TargetLook:
        if self.target == "catheter_end":
            catheter = self.catheter
            density = max(catheter.wall_density, 0.8 * catheter.wall_density + lumen_contrast) + catheter.tip_band
            return TargetLook(density, catheter.width, 2.0 * catheter.width)
        if self.rider is not None:
            rider = self.rider
            return TargetLook(rider.marker_density, min(rider.marker_width, rider.marker_length),
                              max(rider.marker_width, rider.marker_length))
        wire = self.wire
        return TargetLook(wire.tip_density, wire.tip_width, min(wire.tip_segment, 4.0 * wire.tip_width))

    def own_contrast(self, frame: int) -> float:
        """Contrast in the target's own device over the target: an inflated balloon's."""
        if self.rider is None or self.rider.kind == "microcatheter_tip":
            return 0.0
        inflation = float(self.rider.inflation[frame])
        return inflation * (self.rider.body_density + 1.4 * self.rider.inflated_density)

    @property
    def look_alike_kinds(self) -> tuple[str, ...]:
        device = {"wire_tip": ("catheter_end", "coil_end"),
                  "catheter_end": ("wire_tip", "coil_end") if self.wire is not None else ("catheter_bend",),
                  "balloon_marker": ("proximal_marker", "catheter_end", "coil_end", "wire_tip"),
                  "stent_marker": ("proximal_marker", "catheter_end", "coil_end", "wire_tip"),
                  "microcatheter_tip": ("wire_tip", "catheter_end", "coil_end")}[self.target]
        second = ("second_wire_tip",) if self.clutter.second_wire is not None else ()
        return device + second + tuple(look.kind for look in self.clutter.look_alikes)

    def look_alikes(self, frame: int) -> np.ndarray:
        """(K, 2) moved points of ``look_alike_kinds`` in ``frame``: what a tracker may take for the target."""
        cardiac = []
        for kind in self.look_alike_kinds:
            if kind == "catheter_end":
                cardiac.append(self.catheter.points(frame)[0])
            elif kind == "catheter_bend":
                cardiac.append(self.catheter.path.point_at(float(self.catheter.engagement[frame])
                                                           + self.acquisition["catheter_bend_px"]))
            elif kind == "coil_end":
                inserted = float(self.schedule.lengths[frame])
                cardiac.append(self.wire.reference_points(max(inserted - self.wire.tip_segment, 1.0))[-1])
            elif kind == "wire_tip":
                cardiac.append(self.reference_wire(frame)[-1])
            elif kind == "proximal_marker":
                cardiac.append(self.wire.reference.point_at(self.rider.proximal(frame)))
            elif kind == "second_wire_tip":
                cardiac.append(self.clutter.second_wire.reference_points(
                    float(self.clutter.second_schedule.lengths[frame]))[-1])
        points = self.move(frame, np.array(cardiac, np.float32).reshape(-1, 2))
        looks = self.clutter.look_alikes
        if not looks:
            return points.astype(np.float32)
        reference = np.array([look.point for look in looks], np.float32)
        on_heart = np.array([look.cardiac for look in looks])
        clutter = np.where(on_heart[:, None], self.move(frame, reference),
                           self.motion.move_points(frame, reference, cardiac=False))
        return np.vstack([points, clutter]).astype(np.float32)

    # --- what is drawn ---
    def devices(self, frame: int, lumen_contrast: float) -> list[tuple[list[Stroke], bool]]:
        """Each device's strokes in ``frame`` and whether it carries the target."""
        move = lambda points: self.move(frame, points)  # noqa: E731
        devices = [(self.catheter.strokes(move(self.catheter.points(frame)), lumen_contrast),
                    self.target == "catheter_end")]
        if self.wire is not None:
            devices.append((self.wire.strokes(move(self.reference_wire(frame))), self.target == "wire_tip"))
        if self.rider is not None:
            devices.append((self.rider.strokes(self.wire.reference, frame, move), True))
        second = self.clutter.second_wire
        if second is not None:
            inserted = float(self.clutter.second_schedule.lengths[frame])
            devices.append((second.strokes(move(second.reference_points(inserted))), False))
        return devices


def _streams(seed: int, count: int) -> list[np.random.Generator]:
    # Spawned children depend on their index only: adding streams at the end changes no earlier one.
    return [np.random.default_rng(s) for s in np.random.SeedSequence([int(seed), 0x7147]).spawn(count)]


def _main_headings(rng: np.random.Generator) -> list[float]:
    """Left tree: LAD down the front, circumflex round the side; or one right coronary."""
    mirror = rng.choice([-1.0, 1.0])
    if rng.uniform() < 0.75:
        lad = np.pi / 2 + mirror * rng.uniform(-0.9, -0.2)
        circumflex = lad + mirror * rng.uniform(0.8, 1.4)
        headings = [lad, circumflex]
        if rng.uniform() < 0.4:  # a ramus between them
            headings.append(0.5 * (lad + circumflex) + rng.normal(0, 0.1))
        return headings
    return [np.pi / 2 + mirror * rng.uniform(0.3, 1.0)]


def resolve_families(seed: int, look: str | None, frame_time_ms: float | None,
                     families: Mapping[str, FamilyChoice] | None) -> dict[str, str]:
    """The run's families; ``look`` pins the look family, ``frame_time_ms`` overrides the frame rate
    (recorded as the nearest standard rate within 1 %, else as the rate itself)."""
    choices = dict(families or {})
    if look is not None:
        if look not in LOOKS:
            raise ValueError(f"look must be one of {LOOKS}, got {look!r}")
        if "look" in choices and choices["look"] != look:
            raise ValueError(f"look={look!r} contradicts families['look']={choices['look']!r}")
        choices["look"] = look
    drawn = draw_families(seed, choices)
    if frame_time_ms is not None:
        if not frame_time_ms > 0:
            raise ValueError(f"frame_time_ms must be positive, got {frame_time_ms}")
        rate = 1000.0 / frame_time_ms
        nearest = min(FRAME_TIMES_MS, key=lambda name: abs(float(name) - rate))
        drawn["frame_rate"] = nearest if abs(float(nearest) - rate) <= 0.01 * rate else f"{rate:.4g}"
    return drawn


def _engagement(rng: np.random.Generator, frames: int, frame_time_ms: float, mm: float) -> np.ndarray:
    """How far the catheter's end sits back from the ostium: it rides to and fro with each beat
    and drifts as the operator holds it."""
    seconds = np.arange(frames) * frame_time_ms / 1000.0
    base, amplitude = rng.uniform(0.0, 1.5) * mm, rng.uniform(0.0, 2.5) * mm
    period, phase = rng.uniform(2.0, 6.0), rng.uniform(0, 2 * np.pi)
    wobble = np.cumsum(rng.normal(0, 0.08 * mm, frames))
    return np.maximum(base + amplitude * (0.5 + 0.5 * np.sin(2 * np.pi * seconds / period + phase)) + wobble,
                      0.0).astype(np.float32)


def build_scene(seed: int, frames: int, size: int, look: str | None = None, frame_time_ms: float | None = None,
                families: Mapping[str, FamilyChoice] | None = None) -> Scene:
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    if size < 64 or size % 8:
        raise ValueError(f"size must be a multiple of 8 and at least 64, got {size}")
    drawn = resolve_families(seed, look, frame_time_ms, families)
    (r_case, r_anatomy, r_tree, r_motion, r_wire, r_bolus, r_exposure, r_noise, r_identity,
     r_target, r_clutter, r_display, r_catheter) = _streams(seed, 13)
    scale = size / 512.0
    target = drawn["target"]
    frame_time_ms = float(frame_time_ms if frame_time_ms is not None else FRAME_TIMES_MS[drawn["frame_rate"]])
    pixel_spacing_mm = float(r_case.uniform(0.25, 0.35)) / scale
    mm = 1.0 / pixel_spacing_mm
    box_size = float(r_case.uniform(9.5, 14.5))  # readers draw ~12 +- 3 px at any resolution
    # Readers box the end of an elongated device leaning a little proximally, a marker band on its centre.
    box_proximal_shift = float(r_case.uniform(0.0, 0.25)) * (0.0 if target in RIDERS else 1.0)
    acquisition = {
        "box_size_px": round(box_size, 3),
        "magnification": round(float(r_case.uniform(1.15, 1.5)), 4),
        "source_to_detector_mm": round(float(r_case.uniform(950, 1200)), 1),
        "primary_angle": round(float(r_case.uniform(-45, 45)), 1),
        "secondary_angle": round(float(r_case.uniform(-35, 35)), 1),
        "kvp": float(round(r_case.uniform(70, 95))),
    }

    anatomy = build_anatomy(r_anatomy, size)
    hc, hr = anatomy.heart_center, anatomy.heart_radius
    ostium = (float(np.clip(hc[0] + r_tree.uniform(-0.35, 0.15) * hr, 0.2 * size, 0.7 * size)),
              float(np.clip(hc[1] - r_tree.uniform(0.45, 0.75) * hr, 0.18 * size, 0.45 * size)))
    segments = grow_tree(r_tree, size, ostium, _main_headings(r_tree), margin=0.12 * size)
    probe = VesselTree(segments, np.zeros((1, 1), np.float32), np.zeros((1, 1), np.float32))

    # The wired vessel: long enough for a device and the wire beyond it where one rides the wire.
    needed = (220 if target in RIDERS else 90) * scale
    candidates = probe.wire_paths(min_length=needed) or probe.wire_paths(min_length=90 * scale) \
        or list(range(len(segments)))
    weights = np.array([segments[i].distance[-1] / (1 + segments[i].depth) for i in candidates])
    chosen = int(r_wire.choice(candidates, p=weights / weights.sum()))
    centreline, radii = probe.path_to(chosen)

    # The catheter leaves the ostium on the side away from the wired vessel.
    away = float(np.arctan2(*(ostium - centreline[min(len(centreline) - 1, 30)])[::-1]))
    catheter = Catheter(
        path=Path.of(catheter_path(r_catheter, size, ostium, away + np.pi)),
        width=float(r_catheter.uniform(3.5, 7.5) * scale), wall_density=float(r_catheter.uniform(0.18, 0.42)),
        tip_band=float(r_catheter.uniform(0.1, 0.3)) if r_catheter.uniform() < 0.35 else 0.0,
        tip_band_length=float(r_catheter.uniform(1.5, 3.0) * mm),
        engagement=_engagement(r_catheter, frames, frame_time_ms, mm))
    acquisition["catheter_bend_px"] = round(float(r_catheter.uniform(35, 70) * scale), 2)
    inside = catheter.path.segment(0.0, _INSIDE_PX * scale)

    def wire_in(rng: np.random.Generator, line: np.ndarray, line_radii: np.ndarray, parked: bool):
        guide = wire_along_vessel(rng, line, line_radii, scale, pixel_spacing_mm, inside=inside)
        entry = guide.entry
        vessel_length = float(guide.along[-1]) - entry
        # A device on the wire needs room before the coil: its coil is at most a quarter of the vessel.
        share = 0.25 if parked else 0.45
        guide = Guidewire(**{**guide.__dict__, "tip_segment": min(guide.tip_segment, share * vessel_length)})
        longest = max(float(guide.along[-1]) - 2.0, entry + guide.tip_segment + 13 * scale)
        lowest = (entry + 0.8 * vessel_length) if parked else entry + guide.tip_segment + 12 * scale
        plan = InsertionSchedule.random(rng, frames, frame_time_ms, min(lowest, longest - 1.0), longest, scale,
                                        speed=0.3 if parked else 1.0)
        return guide, plan, entry

    wire = schedule = rider = None
    with_wire = target != "catheter_end" or r_target.uniform() < 0.55
    if with_wire:
        wire, schedule, entry = wire_in(r_wire, centreline, radii, parked=target in RIDERS)
        acquisition["tip_segment_mm"] = round(wire.tip_segment * pixel_spacing_mm, 2)
    if target in RIDERS:
        beyond = (wire.tip_segment + 2.0 * mm, wire.tip_segment + r_target.uniform(3.0, 25.0) * mm)
        rider = riding_device(r_target, target, schedule.lengths, entry, beyond, frames, frame_time_ms,
                              pixel_spacing_mm, scale)
        acquisition["marker_spacing_mm"] = round(rider.spacing * pixel_spacing_mm, 2)
        acquisition["marker_length_mm"] = round(rider.marker_length * pixel_spacing_mm, 2)
        acquisition["inflated_frames"] = int((rider.inflation > 0.5).sum())

    bolus = Bolus.random(r_bolus, frames, frame_time_ms, size, drawn["contrast"])
    # Vessels overlapping the target: now and then a branch from elsewhere crosses over it.
    crossing = drawn["contrast"] != "none" and r_bolus.uniform() < 0.35
    if crossing:
        scene_frame = int(r_bolus.integers(frames))
        reference = (catheter.points(scene_frame)[0] if target == "catheter_end" else
                     wire.reference.point_at(float(rider.distal[scene_frame])) if rider is not None else
                     wire.reference_points(float(schedule.lengths[scene_frame]))[-1])
        segment = crossing_vessel(r_bolus, segments, reference, set(_chain(segments, chosen)), size)
        if segment is not None:
            segments = segments + [segment]
        crossing = segment is not None
    acquisition["crossing_vessel"] = bool(crossing)
    thickness, distance = render_tree(segments, size)
    tree = VesselTree(segments, thickness, distance)

    def second_wire(rng: np.random.Generator):
        others = [i for i in tree.wire_paths(min_length=90 * scale) if i not in _chain(segments, chosen)]
        if not others:
            return None, None
        line, line_radii = tree.path_to(int(rng.choice(others)))
        guide, plan, _ = wire_in(rng, line, line_radii, parked=True)
        return guide, plan

    spare = [i for i in tree.wire_paths(min_length=90 * scale) if i not in _chain(segments, chosen)]
    clutter = build_clutter(r_clutter, drawn["clutter"], size, pixel_spacing_mm, hc,
                            second_wire if spare else None)
    acquisition["clutter"] = list(clutter.kinds)
    if clutter.kinds:
        anatomy = Anatomy(anatomy.chest + clutter.chest, anatomy.heart + clutter.heart, anatomy.spine,
                          anatomy.heart_center, anatomy.heart_radius)

    motion = MotionModel.random(r_motion, frames, size, frame_time_ms, hc, hr, drawn["motion"], drawn["pan"] == "pan")
    acquisition["heart_rate_hz"] = round(float(np.mean(np.diff(motion.beat_phases))) * 1000.0 / frame_time_ms, 3) \
        if frames > 1 else 0.0
    exposure = Exposure.random(r_exposure, drawn["look"], frames, size, drawn["dose"], drawn["lag"])
    display = DisplayChain.random(r_display, drawn)
    acquisition.update({
        "counts": round(exposure.counts, 1), "electronic_noise": round(exposure.electronic_noise, 2),
        "lag": round(exposure.lag, 3), "tone": display.tone, "gamma": round(display.gamma, 3),
        "bits": display.bits, "jpeg_quality": display.jpeg_quality, "contrast_peak": round(bolus.peak, 3),
    })
    return Scene(
        seed=int(seed), frames=frames, size=size, families=drawn, frame_time_ms=frame_time_ms,
        pixel_spacing_mm=round(pixel_spacing_mm, 5), box_size=box_size, box_proximal_shift=box_proximal_shift,
        anatomy=anatomy, tree=tree, catheter=catheter, wire=wire, schedule=schedule, rider=rider, clutter=clutter,
        motion=motion, bolus=bolus, exposure=exposure, display=display,
        field_of_view=FieldOfView.random(r_exposure, size, drawn["field"]),
        dsa_residual=float(r_exposure.uniform(0.05, 0.2)), noise_rng=r_noise,
        patient=made_up_patient(r_identity), acquisition=acquisition,
    )


def _chain(segments, index: int) -> list[int]:
    """Segment ``index`` and its ancestors: the vessels a wire in it runs through."""
    chain = []
    while index is not None:
        chain.append(index)
        index = segments[index].parent
    return chain
