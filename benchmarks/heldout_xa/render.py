"""Render a scene frame by frame: attenuation layers, exposure, visibility, stored values.

Per frame the layers are: the chest (three rigidly moved layers), the heart's shadow (the
projected ellipsoid, computed at a quarter of the resolution: it is smooth), iodine (the
vessels, the guiding catheter's lumen, reflux at the ostium), the target's own parts, and
every other device and look-alike. All are line integrals, so where things overlap they add.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from annotations.boxes import Box
from benchmarks.heldout_xa.anatomy import shifted
from benchmarks.heldout_xa.detector import Exposure
from benchmarks.heldout_xa.devices import Piece
from benchmarks.heldout_xa.geometry import MotionState
from benchmarks.heldout_xa.raster import arc_weights, render_vessels, splat_convolve, tube_kernel
from benchmarks.heldout_xa.scene import Scene
from benchmarks.heldout_xa.storage import BurntText, StoredMapping
from benchmarks.heldout_xa.visibility import check

_SHADOW_FACTOR = 4


@dataclass
class RenderedRun:
    scene: Scene
    stored: np.ndarray  # (N, H, W) uint8 or uint16
    mapping: StoredMapping
    boxes: list[Box]
    visible: list[bool]
    reasons: list[str | None]
    target_points: np.ndarray  # (N, 2) pixel corners, unclipped
    distractors: dict[str, list[list[float] | None]]
    details: list[dict] = field(default_factory=list)


def _vessel_samples(scene: Scene) -> dict[str, np.ndarray]:
    """The tree's centreline samples, all vessels concatenated."""
    samples = {key: np.concatenate([getattr(v, key) for v in scene.vessels])
               for key in ("theta", "phi", "height", "radius", "along")}
    samples["starts"] = np.cumsum([0] + [len(v.theta) for v in scene.vessels])
    return samples


class Renderer:
    def __init__(self, scene: Scene):
        self.scene = scene
        size = scene.size
        self.vessels = _vessel_samples(scene)
        self.kernels: dict = {}
        small = size // _SHADOW_FACTOR
        coords = (np.arange(small) + 0.5) * _SHADOW_FACTOR
        gx, gy = np.meshgrid(coords, coords)
        self.shadow_grid = np.stack([gx, gy], axis=-1)
        self.chest_anchor = scene.heart.center.copy()
        self.base_pan = scene.timeline.pan[0].copy()
        self.anchor_uv = scene.camera.project(self.chest_anchor, self.base_pan)[0]
        self.view_axis = scene.camera.rotation.T @ np.array([0.0, 0.0, 1.0])

    # -- layers ------------------------------------------------------------------------------
    def chest(self, state: MotionState) -> np.ndarray:
        scene, camera = self.scene, self.scene.camera
        chest = scene.chest

        def shift(motion):
            return camera.project(self.chest_anchor + motion, state.pan)[0] - self.anchor_uv

        return (shifted(chest.wall, shift(scene.chest_motion(state))) + shifted(chest.diaphragm, shift(state.respiration))
                + shifted(chest.spine, shift(np.zeros(3))))

    def heart_shadow(self, state: MotionState, time_s: float) -> np.ndarray:
        scene = self.scene
        chord = scene.heart.ellipsoid_chord(scene.camera, self.shadow_grid, state).astype(np.float32)
        mu = scene.chest.heart_mu
        blush = 0.0
        if scene.families["contrast"] == "dense":
            # Myocardial blush: the muscle greys a little once contrast has reached it.
            late = scene.bolus.concentration(time_s, np.array([600.0]))[0]
            blush = 0.0012 * late * scene.iodine_mu / 0.25
        # Pericardial fat and the atria soften the ellipsoid's edge.
        layer = cv2.GaussianBlur(chord * (mu + blush), (0, 0), 6.0 / scene.spacing_mm / _SHADOW_FACTOR)
        return cv2.resize(layer, (scene.size, scene.size), interpolation=cv2.INTER_LINEAR)

    def iodine(self, layer: np.ndarray, state: MotionState, time_s: float) -> None:
        scene = self.scene
        if scene.bolus.peak == 0.0:
            return
        concentration = scene.bolus.concentration(time_s, self.vessels["along"])
        if float(concentration.max()) >= 1e-4:
            points = scene.heart.surface(self.vessels["theta"], self.vessels["phi"], self.vessels["height"], state)
            uv, scale = scene.camera.project(points, state.pan)
            weights = np.zeros(len(points))
            for a, b in zip(self.vessels["starts"][:-1], self.vessels["starts"][1:]):
                weights[a:b] = arc_weights(points[a:b])
            render_vessels(layer, uv, self.vessels["radius"] * scale,
                           weights * scene.iodine_mu * concentration)
        if scene.reflux > 0:
            amount = scene.bolus.in_catheter(time_s) * scene.reflux
            if amount > 1e-3:
                theta, phi, height = scene.guide.anchor
                ostium = scene.heart.surface(np.array(theta), np.array(phi), np.array(height), state)
                uv, scale = scene.camera.project(ostium, state.pan)
                sigma = 5.0 * float(scale)
                half = int(3 * sigma) + 1
                x0, y0 = int(uv[0]) - half, int(uv[1]) - half
                rows = (max(y0, 0), min(y0 + 2 * half, scene.size))
                cols = (max(x0, 0), min(x0 + 2 * half, scene.size))
                if rows[1] > rows[0] and cols[1] > cols[0]:  # the ostium's cloud reaches into the field
                    ys, xs = np.mgrid[rows[0]:rows[1], cols[0]:cols[1]]
                    cloud = amount * np.exp(-((xs + 0.5 - uv[0]) ** 2 + (ys + 0.5 - uv[1]) ** 2) / (2 * sigma ** 2))
                    layer[ys, xs] += cloud.astype(np.float32)

    def devices(self, pieces: list[Piece], state: MotionState, layers: dict[str, np.ndarray]) -> None:
        """Splat every device part; pieces of one part (a stent's rings, a lead's sections) together."""
        camera = self.scene.camera
        by_part: dict = {}
        for piece in pieces:
            key = piece.part if piece.end is None else (piece.part, id(piece))  # a cut end is drawn alone
            by_part.setdefault(key, []).append(piece)
        for group in by_part.values():
            part = group[0].part
            points = np.concatenate([piece.points.reshape(-1, 3) for piece in group])
            weights = np.concatenate([piece.weights for piece in group]).astype(np.float64)
            uv, scale = camera.project(points, state.pan)
            # Kernels are cached on a 2 % grid of the projected scale.
            typical = float(np.exp(np.round(np.log(float(scale[len(scale) // 2])) / 0.02) * 0.02))
            key = (part.rings, typical)
            kernel = self.kernels.get(key)
            if kernel is None:
                kernel = self.kernels[key] = tube_kernel([(radius * typical, mu) for radius, mu in part.rings])
            role = part.role
            target = layers["target"] if role == "target" else layers["iodine"] if role == "lumen" else layers["other"]
            if group[0].end is None:
                splat_convolve(target, uv, weights, kernel)
            else:
                self._cut(target, uv, weights, kernel, group[0].end, state, typical * max(r for r, _ in part.rings))

    def _cut(self, layer: np.ndarray, uv: np.ndarray, weights: np.ndarray, kernel: np.ndarray,
             end: tuple[np.ndarray, np.ndarray], state: MotionState, radius_px: float) -> None:
        """Splat a tube whose centreline runs on past its end, then clear the strip ahead of the
        end (as wide as the tube) so that it ends flat at the end plane."""
        camera = self.scene.camera
        scratch = np.zeros_like(layer)
        splat_convolve(scratch, uv, weights, kernel)
        tip, scale = camera.project(end[0], state.pan)
        ahead, _ = camera.project(end[0] + end[1], state.pan)
        along_per_mm = float(np.linalg.norm(ahead - tip))
        # An end seen nearly end-on has no cap to clear (and its direction on the image means little).
        if along_per_mm >= 0.5 * float(scale):
            direction = (ahead - tip) / along_per_mm
            reach = 2 * radius_px + 3 * self.scene.step_mm * float(scale) + 2
            half = int(np.ceil(reach + radius_px + 2))
            x0, y0 = max(int(tip[0]) - half, 0), max(int(tip[1]) - half, 0)
            x1, y1 = min(int(tip[0]) + half + 1, layer.shape[1]), min(int(tip[1]) + half + 1, layer.shape[0])
            if x1 > x0 and y1 > y0:
                cols = (np.arange(x0, x1) + 0.5 - tip[0])[None, :]
                rows = (np.arange(y0, y1) + 0.5 - tip[1])[:, None]
                forward = rows * direction[1] + cols * direction[0]
                sideways = np.abs(cols * direction[1] - rows * direction[0])
                strip = (forward > 0) & (forward <= reach) & (sideways <= radius_px + 1.5)
                scratch[y0:y1, x0:x1][strip] = 0.0
        layer += scratch

    def attenuation(self, frame: int, state: MotionState, keep=None,
                    contrast: bool = True) -> tuple[np.ndarray, dict[str, np.ndarray], object]:
        scene, size = self.scene, self.scene.size
        time_s = scene.time_s(frame)
        content = scene.content(frame, state)
        layers = {name: np.zeros((size, size), np.float32) for name in ("target", "iodine", "other")}
        pieces = [p for p in content.pieces if keep is None or keep(p)]
        self.devices(pieces, state, layers)
        if contrast:
            self.iodine(layers["iodine"], state, time_s)
        else:
            layers["iodine"][:] = 0
        total = self.chest(state) + self.heart_shadow(state, time_s) + layers["iodine"] + layers["other"] + layers["target"]
        return total, layers, content


class FirstFrameHidden(Exception):
    """The target cannot be seen in frame 0, where trackers are initialised."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


def render_run(scene: Scene, require_first_visible: bool = False) -> RenderedRun:
    """Every frame of ``scene``; with ``require_first_visible``, stop at frame 0 (raising
    FirstFrameHidden) if the target is not visible there."""
    size, frames = scene.size, scene.frames
    renderer = Renderer(scene)
    exposure = Exposure(scene.detector, scene.beam, scene.noise_rng)
    inside = scene.opening > 0.5
    families = scene.families
    bits = int(families["bits"])
    text = None
    if families["text"] == "burnt_in":
        text = BurntText.random(scene.text_rng, size, scene.camera.primary_deg, scene.camera.secondary_deg,
                                families["fps"], frames)
    stored = np.empty((frames, size, size), np.uint8 if bits == 8 else np.uint16)
    boxes, visible, reasons, details, points = [], [], [], [], []
    distractors: dict[str, list] = {}
    mapping = None
    previous_uv = None
    blank = scene.opening < 0.02 if families["field"] == "ii_circle" else None
    pan_origin = scene.camera.project(scene.heart.center, scene.timeline.pan[0])[0]
    for frame in range(frames):
        state = scene.state(frame)
        attenuation, layers, content = renderer.attenuation(frame, state)
        if frame == 0:
            exposure.set_dose(attenuation, inside)
            if scene.mask_state is not None:
                # The mask was taken before the target's device went in, and before contrast.
                mask, _, _ = renderer.attenuation(0, scene.mask_state, keep=_in_mask, contrast=False)
                exposure.set_mask(mask)
        if scene.mask_state is not None:
            exposure.follow_pan(scene.camera.project(scene.heart.center, state.pan)[0] - pan_origin)
        values = exposure.frame(attenuation)
        if frame == 0:
            exposure.set_window(values, inside)
            mapping = StoredMapping.for_run(scene.text_rng, exposure, bits, families["photometric"])
        text_mask = text.mask(size, frame) if text is not None else None
        if blank is not None:  # an intensifier's system blanks what lies outside its circle
            values = np.where(blank, np.float32(exposure.window[0] - 1.0), values)
        stored[frame] = mapping.store(values, exposure, text_mask)
        uv, _ = scene.camera.project(content.target, state.pan)
        step = 0.0 if previous_uv is None else float(np.linalg.norm(uv - previous_uv))
        previous_uv = uv
        cover = layers["iodine"] + layers["other"]
        seen, why, info = check(exposure, uv, scene.box_px, attenuation, layers["target"], cover, layers["iodine"],
                                exposure.last_expected, scene.opening, text_mask, step)
        if frame == 0 and require_first_visible and not seen:
            raise FirstFrameHidden(why)
        half = scene.box_px / 2
        centre = np.clip(uv, half, size - half)
        boxes.append(Box.from_center(float(centre[0]), float(centre[1]), scene.box_px))
        visible.append(bool(seen))
        reasons.append(why)
        details.append(info)
        points.append(uv)
        seen_names: dict[str, int] = {}
        for name, point in content.distractors:
            # Several of a kind (ECG snaps, clips, sternal wires) are numbered in a fixed order.
            seen_names[name] = seen_names.get(name, 0) + 1
            key = name if seen_names[name] == 1 else f"{name}_{seen_names[name]}"
            where, _ = scene.camera.project(point, state.pan)
            track = distractors.setdefault(key, [None] * frames)
            if 0 <= where[0] < size and 0 <= where[1] < size:
                track[frame] = [round(float(where[0]), 2), round(float(where[1]), 2)]
    return RenderedRun(scene, stored, mapping, boxes, visible, reasons, np.asarray(points), distractors, details)


def _in_mask(piece: Piece) -> bool:
    """The DSA mask was taken before the target's device and its wire went in: it holds the
    guiding catheter (unless that is the target) and the look-alikes."""
    if piece.part.role in ("target", "carrier", "lumen"):
        return False
    return piece.part.role == "lookalike" or piece.part.name.startswith("guide")
