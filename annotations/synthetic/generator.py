"""``generate_case``: one synthetic coronary run with its ground-truth tip boxes.

The static layers (chest, heart shadow, spine, vessel tree, field of view) are built
once per case; each frame then warps the moving layers with the motion field, fills the
tree with the bolus, draws the catheter and the wire from their moved centrelines and
exposes the sum. Every random choice comes from the case seed through separate
streams, so a case is reproducible and changing one aspect does not reshuffle the rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from annotations.boxes import Box
from annotations.synthetic.anatomy import FieldOfView, build_anatomy
from annotations.synthetic.devices import (InsertionSchedule, catheter_path, draw_catheter, draw_wire,
                                           wire_along_vessel)
from annotations.synthetic.identity import made_up_patient
from annotations.synthetic.imaging import Exposure, expose
from annotations.synthetic.motion import MotionModel, WarpGrid, warp
from annotations.synthetic.vessels import Bolus, build_tree

LOOKS = ("dsa", "fluoro")
_CONTRAST_PER_PX = 0.11  # attenuation per px of iodine-filled vessel thickness at 512 px


@dataclass
class SyntheticCase:
    name: str
    seed: int
    look: str
    frames: np.ndarray  # (N, H, W) uint8
    boxes: list[Box]
    visible: list[bool]
    pixel_spacing_mm: float
    frame_time_ms: float
    patient: dict[str, str]
    tip_points: np.ndarray  # (N, 2) distal end of the wire, px
    hidden_reasons: list[str | None]
    acquisition: dict[str, float] = field(default_factory=dict)
    distractors: np.ndarray | None = None  # (N, 2) catheter tip: where a wrong box may land

    @property
    def size(self) -> int:
        return int(self.frames.shape[1])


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


def generate_case(seed: int, frames: int = 90, size: int = 512, look: str | None = None,
                  frame_time_ms: float | None = None) -> SyntheticCase:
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
    spacing_512 = float(r_case.uniform(0.25, 0.35))
    pixel_spacing_mm = spacing_512 / scale
    # Readers draw the tip box at ~12 +- 3 px whatever the resolution.
    box_size = float(r_case.uniform(9.5, 14.5))
    box_proximal_shift = float(r_case.uniform(0.0, 0.25))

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
    tip_segment = min(wire.tip_segment, 0.45 * float(wire.along[-1]))
    wire = type(wire)(**{**wire.__dict__, "tip_segment": tip_segment})
    min_inserted = tip_segment + 12 * scale
    schedule = InsertionSchedule.random(r_wire, frames, frame_time_ms, min_inserted,
                                        max(float(wire.along[-1]) - 2.0, min_inserted + 1.0), scale)
    catheter = catheter_path(r_wire, size, ostium, float(headings[0]) if len(headings) == 1
                             else float(np.mean(headings)))
    catheter_width = float(r_wire.uniform(4.0, 6.0) * scale)
    catheter_density = float(r_wire.uniform(0.22, 0.38))

    motion = MotionModel.random(r_motion, frames, size, frame_time_ms, hc, hr)
    bolus = Bolus.random(r_bolus, frames, frame_time_ms, size)
    exposure = Exposure.random(r_exposure, look, frames, size)
    fov = FieldOfView.random(r_exposure, size)
    dsa_residual = float(r_exposure.uniform(0.05, 0.2))
    mu = _CONTRAST_PER_PX / scale

    on_tree = tree.thickness > 1e-3
    tree_thickness, tree_distance = tree.thickness[on_tree], tree.distance[on_tree]
    tree_distance = np.where(np.isfinite(tree_distance), tree_distance, 1e6).astype(np.float32)
    grid = WarpGrid(size)
    canvas = np.zeros((size, size), np.uint8)
    vessel_layer = np.zeros((size, size), np.float32)
    anatomy_at_mask = None

    images = np.empty((frames, size, size), np.uint8)
    tips = np.empty((frames, 2), np.float32)
    catheter_tips = np.empty((frames, 2), np.float32)
    visible, reasons = [], []
    for f in range(frames):
        maps = motion.inverse_maps(f, grid)
        vessel_layer[on_tree] = tree_thickness * bolus.concentration(f, tree_distance) * mu
        heart = warp(anatomy.heart + vessel_layer, maps)
        shift = motion.respiration[f]
        chest = cv2.warpAffine(anatomy.chest, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (size, size),
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        moved_catheter = motion.move_points(f, catheter)
        reference_wire = wire.reference_points(float(schedule.lengths[f]))
        moved_wire = motion.move_points(f, reference_wire)
        catheter_layer = draw_catheter(canvas, moved_catheter, catheter_width, catheter_density,
                                       lumen_contrast=0.5 * bolus.injecting(f))
        wire_layer = draw_wire(canvas, wire, moved_wire)
        anatomy_now = chest + anatomy.spine
        attenuation = anatomy_now + heart + catheter_layer + wire_layer
        mask = None
        if look == "dsa":
            heart_only = warp(anatomy.heart, maps)
            anatomy_now = anatomy_now + heart_only
            if anatomy_at_mask is None:
                anatomy_at_mask = anatomy_now
            # An ECG-gated mask matches the phase; only part of the motion shows as residue.
            mask = anatomy_now - dsa_residual * (anatomy_now - anatomy_at_mask)
        images[f] = expose(r_noise, exposure, f, attenuation, mask, fov.vignette, fov.mask)
        tips[f] = moved_wire[-1]
        catheter_tips[f] = moved_catheter[0]
        seen, why = _tip_visibility(exposure, f, images[f], wire, tips[f], reference_wire[-1], vessel_layer,
                                    catheter_layer, attenuation, fov.mask, mask)
        visible.append(seen)
        reasons.append(why)

    boxes = _tip_boxes(tips, [wire_dir for wire_dir in _tip_directions(motion, wire, schedule)], box_size,
                       box_proximal_shift, size)
    return SyntheticCase(
        name=f"synthetic-{seed}", seed=int(seed), look=look, frames=images, boxes=boxes, visible=visible,
        pixel_spacing_mm=round(pixel_spacing_mm, 5), frame_time_ms=float(frame_time_ms),
        patient=made_up_patient(r_identity), tip_points=tips, hidden_reasons=reasons,
        acquisition={
            "box_size_px": round(box_size, 3),
            "heart_rate_hz": round(float(np.mean(np.diff(motion.beat_phases))) * 1000.0 / frame_time_ms, 3)
            if frames > 1 else 0.0,
            "tip_segment_mm": round(tip_segment * pixel_spacing_mm, 2),
            "magnification": round(float(r_case.uniform(1.15, 1.5)), 4),
            "source_to_detector_mm": round(float(r_case.uniform(950, 1200)), 1),
            "primary_angle": round(float(r_case.uniform(-45, 45)), 1),
            "secondary_angle": round(float(r_case.uniform(-35, 35)), 1),
            "kvp": round(float(r_case.uniform(70, 95))),
        },
        distractors=catheter_tips,
    )


def _tip_directions(motion: MotionModel, wire, schedule: InsertionSchedule) -> list[np.ndarray]:
    """Unit vector from the tip back along the wire, per frame (the box leans proximally)."""
    directions = []
    for f, inserted in enumerate(schedule.lengths):
        back = wire.reference_points(max(float(inserted) - 4.0, 1.0))[-1]
        tip = wire.reference_points(float(inserted))[-1]
        moved = motion.move_points(f, np.stack([back, tip]))
        vector = moved[0] - moved[1]
        directions.append(vector / max(float(np.linalg.norm(vector)), 1e-6))
    return directions


def _tip_boxes(tips: np.ndarray, directions: list[np.ndarray], box_size: float, shift: float,
               size: int) -> list[Box]:
    boxes = []
    half = box_size / 2
    for tip, direction in zip(tips, directions):
        center = tip + direction * shift * box_size
        cx = float(np.clip(center[0], half, size - half))
        cy = float(np.clip(center[1], half, size - half))
        boxes.append(Box.from_center(cx, cy, box_size))
    return boxes


def _tip_visibility(exposure: Exposure, frame: int, image: np.ndarray, wire, tip: np.ndarray,
                    reference_tip: np.ndarray,
                    vessel_layer: np.ndarray, catheter_layer: np.ndarray, attenuation: np.ndarray,
                    field: np.ndarray, mask: np.ndarray | None) -> tuple[bool, str | None]:
    """Would a reader see the tip? Contrast-to-noise of the coil against what lies over it."""
    size = field.shape[0]
    col, row = (int(np.clip(v, 0, size - 1)) for v in tip)
    rcol, rrow = (int(np.clip(v, 0, size - 1)) for v in reference_tip)
    if field[row, col] < 0.5:
        return False, "outside_field"
    window = (slice(max(row - 2, 0), row + 3), slice(max(col - 2, 0), col + 3))
    rwindow = (slice(max(rrow - 2, 0), rrow + 3), slice(max(rcol - 2, 0), rcol + 3))
    # The coil's peak survives blur in proportion to its width against the blur's.
    coil = wire.tip_density * min(1.0, wire.tip_width / (2.5 * exposure.system_blur + 1e-6))
    contrast_over = float(vessel_layer[rwindow].max())
    catheter_over = float(catheter_layer[window].max())
    noise = exposure.noise_grey_levels(frame, float(attenuation[row, col]))
    cnr = exposure.gain * coil / max(noise, 1e-6)
    surround = image[max(row - 7, 0):row + 8, max(col - 7, 0):col + 8]
    grey = float(np.median(surround))
    if contrast_over > 2.0 * coil or (contrast_over > 1.0 * coil and cnr < 6.0):
        return False, "dense_contrast"
    if catheter_over > 1.2 * coil:
        return False, "behind_catheter"
    if grey < 15:
        return False, "saturated"
    if cnr < 3.0:
        return False, "low_dose" if frame in exposure.low_dose_frames else "noise"
    return True, None
