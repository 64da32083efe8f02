"""``generate_case``: one synthetic coronary run with its ground-truth target boxes.

The static layers (chest, heart shadow, spine, clutter, vessel tree, field of view) are
built once per case (see scene.py); each frame then warps the moving layers with the
motion field, fills the tree with the bolus, draws the devices from their moved
centrelines, exposes the sum, filters it in time and maps it through the display chain.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import cv2
import numpy as np

from annotations.boxes import Box
from annotations.synthetic.devices import TO_CORNERS, draw_device
from annotations.synthetic.families import FamilyChoice
from annotations.synthetic.imaging import Chain, Lag
from annotations.synthetic.motion import WarpGrid, warp
from annotations.synthetic.scene import LOOKS, Scene, build_scene
from annotations.synthetic.visibility import target_visibility

_CONTRAST_PER_PX = 0.075  # attenuation per px of iodine-filled vessel thickness at 512 px
_CATHETER_LUMEN_CONTRAST = 0.5

__all__ = ["LOOKS", "StoredRun", "SyntheticCase", "generate_case", "target_boxes"]


@dataclass(frozen=True)
class StoredRun:
    """The run as its DICOM file stores it; the reader's display mapping gives back the frames."""

    pixels: np.ndarray  # (N, H, W) uint8 or uint16
    bits: int
    photometric: str  # "MONOCHROME2" or "MONOCHROME1"
    window_center: float | None  # VOI window of the stored values (None for 8 bits: already windowed)
    window_width: float | None
    jpeg_quality: int  # 0 where the frames never went through JPEG


@dataclass
class SyntheticCase:
    name: str
    seed: int
    look: str
    frames: np.ndarray  # (N, H, W) uint8, dense-is-dark, as a reader of the stored run shows them
    boxes: list[Box]
    visible: list[bool]
    pixel_spacing_mm: float
    frame_time_ms: float
    patient: dict[str, str]
    tip_points: np.ndarray  # (N, 2) the target's end (a coil tip, a catheter end, a marker band), px
    hidden_reasons: list[str | None]  # why the target is not visible, per frame (None where it is)
    acquisition: dict = field(default_factory=dict)
    families: dict[str, str] = field(default_factory=dict)  # the value each family drew (families.py)
    look_alikes: np.ndarray | None = None  # (N, K, 2) what a tracker most often takes for the target
    look_alike_kinds: tuple[str, ...] = ()  # (K,) what each look-alike is; the first is the one a tired
    # reader boxes instead of the target
    coil_ends: np.ndarray | None = None  # (N, 2) the wire coil's proximal end (None without a wire)
    tip_cover: np.ndarray | None = None  # (N,) how dense what lies over the target is (a filled vessel,
    # another device, clutter), as a share of the target's own density: 0 on clear background; above 1.2
    # the target is never seen; training can draw more frames under a band (train.covered_fraction)
    stored: StoredRun | None = None

    @property
    def size(self) -> int:
        return int(self.frames.shape[1])

    @property
    def target(self) -> str:
        return self.families.get("target", "wire_tip")

    @property
    def distractors(self) -> np.ndarray | None:
        """(N, 2) the look-alike a tired reader boxes instead of the target."""
        return None if self.look_alikes is None else self.look_alikes[:, 0]


def generate_case(seed: int, frames: int = 90, size: int = 512, look: str | None = None,
                  frame_time_ms: float | None = None,
                  families: Mapping[str, FamilyChoice] | None = None) -> SyntheticCase:
    """A synthetic run; the same arguments always give the same case. ``families`` pins, restricts
    or excludes family values (families.py); ``look`` pins the look family and ``frame_time_ms`` the
    frame rate. Labels are in the frames' pixel-corner coordinates."""
    scene = build_scene(seed, frames, size, look, frame_time_ms, families)
    anatomy, motion, tree, bolus = scene.anatomy, scene.motion, scene.tree, scene.bolus
    fov = scene.field_of_view
    inside = fov.mask > 0.5
    exposure = scene.exposure.with_brightness(float(np.median(
        (anatomy.chest + anatomy.spine + anatomy.heart)[inside] - 0.25 * np.log(fov.vignette[inside]))))
    chain = scene.display
    imaging = Chain(exposure, fov.vignette, fov.mask)
    lag = Lag(exposure.lag)
    mu = _CONTRAST_PER_PX * 512.0 / size * bolus.strength
    on_tree = tree.thickness > 1e-3
    tree_thickness = tree.thickness[on_tree]
    tree_distance = np.where(np.isfinite(tree.distance[on_tree]), tree.distance[on_tree], 1e6).astype(np.float32)
    grid = WarpGrid(size)
    vessel_layer = np.zeros((size, size), np.float32)
    devices = np.zeros((size, size), np.float32)
    anatomy_at_mask = None
    clutter = scene.clutter if scene.clutter.kinds else None

    images = np.empty((frames, size, size), np.uint8)
    stored = np.empty((frames, size, size), np.uint16 if chain.stored_bits > 8 else np.uint8)
    targets = np.empty((frames, 2), np.float32)
    look_alikes = np.empty((frames, len(scene.look_alike_kinds), 2), np.float32)
    visible, reasons, cover = [], [], []
    for f in range(frames):
        maps = motion.inverse_maps(f, grid)
        vessel_layer[on_tree] = tree_thickness * bolus.concentration(f, tree_distance) * mu
        heart = warp(anatomy.heart + vessel_layer, maps)
        shift = motion.chest_shift(f)
        chest = _shifted(anatomy.chest, shift)
        reference = scene.target_reference(f)
        targets[f] = motion.move_points(f, reference[None])[0]
        look_alikes[f] = scene.look_alikes(f)
        lumen = _CATHETER_LUMEN_CONTRAST * bolus.injecting(f)
        devices[:] = 0.0
        device_cover = 0.0
        for strokes, carries_target in scene.devices(f, lumen):
            drawn = draw_device(strokes, size)
            if drawn is None:
                continue
            if not carries_target:
                device_cover = max(device_cover, drawn.peak_near(targets[f]))
            drawn.add_to(devices)
        spine = anatomy.spine if motion.pan is None else _shifted(anatomy.spine, motion.pan[f])
        anatomy_now = chest + spine
        attenuation = anatomy_now + heart + devices
        mask = None
        if scene.look == "dsa":
            anatomy_now = anatomy_now + warp(anatomy.heart, maps)
            if anatomy_at_mask is None:
                anatomy_at_mask = anatomy_now
            # An ECG-gated mask matches the phase; only part of the motion shows as residue.
            mask = anatomy_now - scene.dsa_residual * (anatomy_now - anatomy_at_mask)
        grey, expected = imaging.expose(scene.noise_rng, f, attenuation, mask, probes=targets[f][None])
        grey = lag.apply(grey)
        if f == 0:
            # The system windows on what it sees, not on one frame's noise (nor a dropped pulse's).
            clean, _ = imaging.expose(scene.noise_rng, -1, attenuation, mask, noise=False)
            chain.fit(clean, inside)
        stored[f], images[f] = chain.render(grey)
        col, row = (int(np.clip(v, 0, size - 1)) for v in targets[f])
        seen = target_visibility(
            look=scene.target_look(f, lumen), frame=f, point=targets[f], reference=reference,
            chest_reference=targets[f] - shift, field_mask=fov.mask, exposure=exposure, chain=chain,
            expected_grey=float(expected[0]), attenuation=float(attenuation[row, col]), vessel_layer=vessel_layer,
            device_cover=device_cover, contrast_cover=scene.own_contrast(f), chest_clutter=None if clutter is None else clutter.chest,
            heart_clutter=None if clutter is None else clutter.heart,
            step_px=float(np.hypot(*(targets[f] - targets[f - 1]))) if f else 0.0)
        visible.append(seen.visible)
        reasons.append(seen.reason)
        cover.append(seen.cover)

    # The labels in the frames' pixel-corner coordinates (the scene's points are cv2's).
    to_labels = TO_CORNERS
    coil_ends = None
    if scene.wire is not None:
        coil_ends = np.stack([scene.coil_end(f) for f in range(frames)]).astype(np.float32) + to_labels
    window = chain.written_window()
    run = StoredRun(stored, chain.stored_bits,
                    "MONOCHROME1" if chain.polarity == "monochrome1" else "MONOCHROME2",
                    window.center if chain.stored_bits > 8 else None, window.width if chain.stored_bits > 8 else None,
                    chain.jpeg_quality)
    return SyntheticCase(
        name=f"synthetic-{seed}", seed=int(seed), look=scene.look, frames=images,
        boxes=target_boxes(scene, targets + to_labels), visible=visible, pixel_spacing_mm=scene.pixel_spacing_mm,
        frame_time_ms=scene.frame_time_ms, patient=scene.patient, tip_points=targets + to_labels,
        hidden_reasons=reasons, acquisition={**scene.acquisition, "window": [window.center, window.width]},
        families=dict(scene.families), look_alikes=look_alikes + to_labels, look_alike_kinds=scene.look_alike_kinds,
        coil_ends=coil_ends, tip_cover=np.asarray(cover, np.float32), stored=run,
    )


def _shifted(layer: np.ndarray, shift: np.ndarray) -> np.ndarray:
    size = layer.shape[0]
    return cv2.warpAffine(layer, np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (size, size),
                          flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)


def target_boxes(scene: Scene, targets: np.ndarray) -> list[Box]:
    """The ground-truth box: around the target's end, leaning a little back along an elongated device."""
    boxes = []
    half = scene.box_size / 2
    for frame, target in enumerate(targets):
        center = target + scene.target_direction(frame) * scene.box_proximal_shift * scene.box_size
        cx = float(np.clip(center[0], half, scene.size - half))
        cy = float(np.clip(center[1], half, scene.size - half))
        boxes.append(Box.from_center(cx, cy, scene.box_size))
    return boxes
