"""``generate_case``: one synthetic coronary run with its ground-truth tip boxes.

The static layers (chest, heart shadow, spine, vessel tree, field of view) are built
once per case (see scene.py); each frame then warps the moving layers with the motion
field, fills the tree with the bolus, draws the catheter and the wire from their moved
centrelines and exposes the sum.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from annotations.boxes import Box
from annotations.synthetic.devices import TO_CORNERS, draw_catheter, draw_wire
from annotations.synthetic.imaging import Exposure, expose
from annotations.synthetic.motion import WarpGrid, warp
from annotations.synthetic.scene import LOOKS, Scene, build_scene

_CONTRAST_PER_PX = 0.075  # attenuation per px of iodine-filled vessel thickness at 512 px
_CATHETER_LUMEN_CONTRAST = 0.5

__all__ = ["LOOKS", "SyntheticCase", "generate_case", "tip_boxes"]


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
    hidden_reasons: list[str | None]  # why the tip is not visible, per frame (None where it is)
    acquisition: dict[str, float] = field(default_factory=dict)
    distractors: np.ndarray | None = None  # (N, 2) catheter tip: where a wrong box may land
    coil_ends: np.ndarray | None = None  # (N, 2) the radiopaque coil's proximal end
    tip_cover: np.ndarray | None = None  # (N,) how dense what lies over the tip is (a filled vessel,
    # the catheter), as a share of the coil's own density: 0 on clear background; above 1.2 the
    # tip is never seen; training can draw more frames under a band (train.covered_fraction)

    @property
    def size(self) -> int:
        return int(self.frames.shape[1])

    @property
    def look_alikes(self) -> np.ndarray | None:
        """(N, 2, 2) per frame: the catheter tip and the coil's proximal end, what a tracker most
        often takes for the tip."""
        if self.distractors is None or self.coil_ends is None:
            return None
        return np.stack([self.distractors, self.coil_ends], axis=1)


def generate_case(seed: int, frames: int = 90, size: int = 512, look: str | None = None,
                  frame_time_ms: float | None = None, label_offset_px: float = 0.0) -> SyntheticCase:
    """A synthetic run; the same arguments always give the same case. Its labels are in the frames'
    pixel-corner coordinates; ``label_offset_px`` puts them that far up and left instead, in x and y
    (``TO_CORNERS`` gives the labels of before stop 37 bit for bit, which the first two steps of
    ``make weights`` train on: ``train.label_offset_px``)."""
    scene = build_scene(seed, frames, size, look, frame_time_ms)
    anatomy, motion, tree, wire, bolus = scene.anatomy, scene.motion, scene.tree, scene.wire, scene.bolus
    fov = scene.field_of_view
    inside = fov.mask > 0.5
    exposure = scene.exposure.with_brightness(float(np.median(
        (anatomy.chest + anatomy.spine + anatomy.heart)[inside] - 0.25 * np.log(fov.vignette[inside]))))
    mu = _CONTRAST_PER_PX * 512.0 / size
    on_tree = tree.thickness > 1e-3
    tree_thickness = tree.thickness[on_tree]
    tree_distance = np.where(np.isfinite(tree.distance[on_tree]), tree.distance[on_tree], 1e6).astype(np.float32)
    grid = WarpGrid(size)
    canvas = np.zeros((size, size), np.uint8)
    vessel_layer = np.zeros((size, size), np.float32)
    anatomy_at_mask = None

    images = np.empty((frames, size, size), np.uint8)
    tips = np.empty((frames, 2), np.float32)
    catheter_tips = np.empty((frames, 2), np.float32)
    visible, reasons, cover = [], [], []
    for f in range(frames):
        maps = motion.inverse_maps(f, grid)
        vessel_layer[on_tree] = tree_thickness * bolus.concentration(f, tree_distance) * mu
        heart = warp(anatomy.heart + vessel_layer, maps)
        shift = motion.respiration[f]
        chest = cv2.warpAffine(anatomy.chest, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (size, size),
                               flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        moved_catheter = motion.move_points(f, scene.catheter)
        reference_wire = scene.reference_wire(f)
        moved_wire = motion.move_points(f, reference_wire)
        catheter_layer = draw_catheter(canvas, moved_catheter, scene.catheter_width, scene.catheter_density,
                                       lumen_contrast=_CATHETER_LUMEN_CONTRAST * bolus.injecting(f))
        wire_layer = draw_wire(canvas, wire, moved_wire)
        anatomy_now = chest + anatomy.spine
        attenuation = anatomy_now + heart + catheter_layer + wire_layer
        mask = None
        if scene.look == "dsa":
            anatomy_now = anatomy_now + warp(anatomy.heart, maps)
            if anatomy_at_mask is None:
                anatomy_at_mask = anatomy_now
            # An ECG-gated mask matches the phase; only part of the motion shows as residue.
            mask = anatomy_now - scene.dsa_residual * (anatomy_now - anatomy_at_mask)
        images[f] = expose(scene.noise_rng, exposure, f, attenuation, mask, fov.vignette, fov.mask)
        tips[f] = moved_wire[-1]
        catheter_tips[f] = moved_catheter[0]
        seen, why, over = _tip_visibility(scene, exposure, f, images[f], tips[f], reference_wire[-1], vessel_layer,
                                          catheter_layer, attenuation)
        visible.append(seen)
        reasons.append(why)
        cover.append(over)

    # The labels in the frames' pixel-corner coordinates (the scene's points are cv2's).
    to_labels = TO_CORNERS - label_offset_px
    tips, catheter_tips = tips + to_labels, catheter_tips + to_labels
    return SyntheticCase(
        name=f"synthetic-{seed}", seed=int(seed), look=scene.look, frames=images, boxes=tip_boxes(scene, tips),
        visible=visible, pixel_spacing_mm=scene.pixel_spacing_mm, frame_time_ms=scene.frame_time_ms,
        patient=scene.patient, tip_points=tips, hidden_reasons=reasons, acquisition=scene.acquisition,
        distractors=catheter_tips,
        coil_ends=np.stack([scene.coil_end(f) for f in range(frames)]) + to_labels,
        tip_cover=np.asarray(cover, np.float32),
    )


def tip_boxes(scene: Scene, tips: np.ndarray) -> list[Box]:
    """The ground-truth box: around the coil's distal end, leaning a little proximally."""
    boxes = []
    half = scene.box_size / 2
    for frame, tip in enumerate(tips):
        center = tip + scene.tip_direction(frame) * scene.box_proximal_shift * scene.box_size
        cx = float(np.clip(center[0], half, scene.size - half))
        cy = float(np.clip(center[1], half, scene.size - half))
        boxes.append(Box.from_center(cx, cy, scene.box_size))
    return boxes


def _tip_visibility(scene: Scene, exposure: Exposure, frame: int, image: np.ndarray, tip: np.ndarray, reference_tip: np.ndarray,
                    vessel_layer: np.ndarray, catheter_layer: np.ndarray,
                    attenuation: np.ndarray) -> tuple[bool, str | None, float]:
    """Would a reader see the tip? Contrast-to-noise of the coil against what lies over it.
    Also how dense that cover is, as a share of the coil's density (``SyntheticCase.tip_cover``)."""
    wire = scene.wire
    size = scene.size
    col, row = (int(np.clip(v, 0, size - 1)) for v in tip)
    rcol, rrow = (int(np.clip(v, 0, size - 1)) for v in reference_tip)
    if scene.field_of_view.mask[row, col] < 0.5:
        return False, "outside_field", 0.0
    window = (slice(max(row - 2, 0), row + 3), slice(max(col - 2, 0), col + 3))
    reference_window = (slice(max(rrow - 2, 0), rrow + 3), slice(max(rcol - 2, 0), rcol + 3))
    # The coil's peak survives blur in proportion to its width against the blur's.
    coil = wire.tip_density * min(1.0, wire.tip_width / (2.5 * exposure.system_blur + 1e-6))
    contrast_over = float(vessel_layer[reference_window].max())
    catheter_over = float(catheter_layer[window].max())
    noise = exposure.noise_grey_levels(frame, float(attenuation[row, col]))
    cnr = exposure.gain * coil / max(noise, 1e-6)
    surround = image[max(row - 7, 0):row + 8, max(col - 7, 0):col + 8]
    cover = max(contrast_over, catheter_over) / max(coil, 1e-6)
    # Inside or behind a filled vessel of similar density the coil loses its edge.
    if contrast_over > 1.0 * coil or (contrast_over > 0.6 * coil and cnr < 8.0):
        return False, "dense_contrast", cover
    if catheter_over > 1.2 * coil:
        return False, "behind_catheter", cover
    if float(np.median(surround)) < 15:
        return False, "too_dark", cover
    if cnr < 4.0:
        return False, "low_dose" if frame in exposure.low_dose_frames else "noise", cover
    return True, None, cover
