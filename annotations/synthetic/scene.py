"""Everything random about one case, drawn once from its seed: the scene.

Separate random streams per aspect (anatomy, tree, motion, wire, bolus, exposure,
noise, identity) keep a case reproducible and let one aspect change without reshuffling
the others. The scene knows where the tip is in every frame without rendering a pixel,
which the motion statistics and the boxes use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from annotations.synthetic.anatomy import Anatomy, FieldOfView, build_anatomy
from annotations.synthetic.devices import Guidewire, InsertionSchedule, catheter_path, wire_along_vessel
from annotations.synthetic.identity import made_up_patient
from annotations.synthetic.imaging import Exposure
from annotations.synthetic.motion import MotionModel
from annotations.synthetic.vessels import Bolus, VesselTree, build_tree

LOOKS = ("dsa", "fluoro")


@dataclass
class Scene:
    seed: int
    frames: int
    size: int
    look: str
    frame_time_ms: float
    pixel_spacing_mm: float
    box_size: float
    box_proximal_shift: float
    anatomy: Anatomy
    tree: VesselTree
    wire: Guidewire
    schedule: InsertionSchedule
    catheter: np.ndarray
    catheter_width: float
    catheter_density: float
    motion: MotionModel
    bolus: Bolus
    exposure: Exposure
    field_of_view: FieldOfView
    dsa_residual: float
    noise_rng: np.random.Generator
    patient: dict[str, str]
    acquisition: dict[str, float]

    def reference_wire(self, frame: int) -> np.ndarray:
        return self.wire.reference_points(float(self.schedule.lengths[frame]))

    def tip(self, frame: int) -> np.ndarray:
        return self.motion.move_points(frame, self.reference_wire(frame)[-1:])[0]

    def tip_trajectory(self) -> np.ndarray:
        return np.stack([self.tip(f) for f in range(self.frames)])

    def coil_end(self, frame: int) -> np.ndarray:
        """The radiopaque coil's proximal end: the tip's closest look-alike on the wire itself."""
        inserted = float(self.schedule.lengths[frame])
        point = self.wire.reference_points(max(inserted - self.wire.tip_segment, 1.0))[-1]
        return self.motion.move_points(frame, point[None])[0]

    def tip_direction(self, frame: int) -> np.ndarray:
        """Unit vector from the tip back along the wire (the box leans proximally)."""
        inserted = float(self.schedule.lengths[frame])
        back = self.wire.reference_points(max(inserted - 4.0, 1.0))[-1]
        tip = self.wire.reference_points(inserted)[-1]
        moved = self.motion.move_points(frame, np.stack([back, tip]))
        vector = moved[0] - moved[1]
        return vector / max(float(np.linalg.norm(vector)), 1e-6)


def _streams(seed: int, count: int) -> list[np.random.Generator]:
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


def build_scene(seed: int, frames: int, size: int, look: str | None = None,
                frame_time_ms: float | None = None) -> Scene:
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    if size < 64 or size % 8:
        raise ValueError(f"size must be a multiple of 8 and at least 64, got {size}")
    if look is not None and look not in LOOKS:
        raise ValueError(f"look must be one of {LOOKS}, got {look!r}")
    (r_case, r_anatomy, r_tree, r_motion, r_wire, r_bolus, r_exposure, r_noise, r_identity) = _streams(seed, 9)
    scale = size / 512.0
    look = look or str(r_case.choice(LOOKS))
    if frame_time_ms is None:
        frame_time_ms = 66.7 if r_case.uniform() < 0.8 else 33.3
    pixel_spacing_mm = float(r_case.uniform(0.25, 0.35)) / scale
    box_size = float(r_case.uniform(9.5, 14.5))  # readers draw ~12 +- 3 px at any resolution
    box_proximal_shift = float(r_case.uniform(0.0, 0.25))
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
    headings = _main_headings(r_tree)
    tree = build_tree(r_tree, size, ostium, headings, margin=0.12 * size)

    candidates = tree.wire_paths(min_length=90 * scale) or list(range(len(tree.segments)))
    weights = np.array([tree.segments[i].distance[-1] / (1 + tree.segments[i].depth) for i in candidates])
    chosen = int(r_wire.choice(candidates, p=weights / weights.sum()))
    centreline, radii = tree.path_to(chosen)
    wire = wire_along_vessel(r_wire, centreline, radii, scale, pixel_spacing_mm)
    wire = Guidewire(**{**wire.__dict__, "tip_segment": min(wire.tip_segment, 0.45 * float(wire.along[-1]))})
    min_inserted = wire.tip_segment + 12 * scale
    schedule = InsertionSchedule.random(r_wire, frames, frame_time_ms, min_inserted,
                                        max(float(wire.along[-1]) - 2.0, min_inserted + 1.0), scale)
    # The catheter leaves the ostium on the side away from the wired vessel.
    away = float(np.arctan2(*(ostium - wire.path[min(len(wire.path) - 1, 60)])[::-1]))
    catheter = catheter_path(r_wire, size, ostium, away + np.pi)
    acquisition["tip_segment_mm"] = round(wire.tip_segment * pixel_spacing_mm, 2)

    motion = MotionModel.random(r_motion, frames, size, frame_time_ms, hc, hr)
    acquisition["heart_rate_hz"] = round(float(np.mean(np.diff(motion.beat_phases))) * 1000.0 / frame_time_ms, 3) \
        if frames > 1 else 0.0
    return Scene(
        seed=int(seed), frames=frames, size=size, look=look, frame_time_ms=float(frame_time_ms),
        pixel_spacing_mm=round(pixel_spacing_mm, 5), box_size=box_size, box_proximal_shift=box_proximal_shift,
        anatomy=anatomy, tree=tree, wire=wire, schedule=schedule, catheter=catheter,
        catheter_width=float(r_wire.uniform(4.0, 6.0) * scale), catheter_density=float(r_wire.uniform(0.22, 0.38)),
        motion=motion, bolus=Bolus.random(r_bolus, frames, frame_time_ms, size),
        exposure=Exposure.random(r_exposure, look, frames, size), field_of_view=FieldOfView.random(r_exposure, size),
        dsa_residual=float(r_exposure.uniform(0.05, 0.2)), noise_rng=r_noise,
        patient=made_up_patient(r_identity), acquisition=acquisition,
    )
