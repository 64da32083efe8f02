"""Everything random about one held-out run, drawn once from its seed and its family values.

Separate random streams per aspect (geometry, tree, devices, look-alikes, bolus, chest,
detector, noise) keep a run reproducible. The scene knows where every device is in every
frame without rendering: that is how the motion is scaled to the drawn speed, how the table
is panned so that the target leaves the field (family ``exit``), and how the chest is placed
so that the drawn ``background`` lies under the target.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from benchmarks.heldout_xa.anatomy import Chest, build_chest
from benchmarks.heldout_xa.coronary import Bolus, Vessel, build_tree, grow_vessel, path_to_leaf
from benchmarks.heldout_xa.detector import Detector, field_and_beam
from benchmarks.heldout_xa.devices import Piece, Track, solid, with_cut_end
from benchmarks.heldout_xa.families import LOOKALIKE_KINDS
from benchmarks.heldout_xa.geometry import Camera, Heart, MotionState, Timeline, rotation_about
from benchmarks.heldout_xa.lookalikes import Lookalike, build_lookalikes
from benchmarks.heldout_xa.raster import arc_weights
from benchmarks.heldout_xa.targets import (GuideCatheter, Guidewire, TargetDevice, build_guide, carrier_pieces, carrier_target,
                                           random_carrier, random_wire)

FRAME_TIMES_MS = {"7.5": 1000 / 7.5, "10": 100.0, "15": 1000 / 15, "30": 1000 / 30}
_SPACING = {512: {"fine": (0.15, 0.22), "medium": (0.22, 0.30), "coarse": (0.30, 0.40)},
            1024: {"fine": (0.15, 0.17), "medium": (0.17, 0.20), "coarse": (0.20, 0.25)}}
_VIEWS = {"lao_cranial": ((30, 50), (15, 30)), "lao_caudal": ((35, 55), (-35, -15)),
          "rao_cranial": ((-35, -15), (20, 35)), "rao_caudal": ((-35, -15), (-30, -15)),
          "ap_cranial": ((-10, 10), (25, 40))}
# Mean target step per frame at 512 px and 15 frames/s; other frame rates scale it by 15 / fps.
_SPEED_PX = {"slow": (2.5, 5.0), "typical": (5.5, 10.0), "fast": (10.0, 14.0)}
_HEART_RATE = {"60-80": (60, 80), "80-100": (80, 100), "100-120": (100, 120)}
MAX_STEP_PX = 25.0  # at 512 px


@dataclass
class FrameContent:
    pieces: list[Piece]
    target: np.ndarray  # world mm
    distractors: list[tuple[str, np.ndarray]]


@dataclass
class Scene:
    seed: int
    size: int
    frames: int
    families: dict[str, str]
    spacing_mm: float
    frame_time_ms: float
    box_px: float
    step_mm: float
    camera: Camera
    heart: Heart
    timeline: Timeline
    motion_gain: float
    rest: MotionState
    chest_share: float
    vessels: list[Vessel]
    bolus: Bolus
    iodine_mu: float
    guide: GuideCatheter
    wire: Guidewire | None
    carrier: TargetDevice | None
    lookalikes: list[Lookalike]
    chest: Chest | None = None
    detector: Detector | None = None
    opening: np.ndarray | None = None
    beam: np.ndarray | None = None
    field_notes: dict = field(default_factory=dict)
    mask_state: MotionState | None = None
    reflux: float = 0.0
    notes: dict = field(default_factory=dict)
    noise_rng: np.random.Generator | None = None
    text_rng: np.random.Generator | None = None

    @property
    def target_kind(self) -> str:
        return self.families["target"]

    def time_s(self, frame: int) -> float:
        return frame * self.frame_time_ms / 1000.0

    def state(self, frame: int) -> MotionState:
        return self.timeline.state(frame, self.motion_gain)

    def chest_motion(self, state: MotionState) -> np.ndarray:
        return state.respiration * self.chest_share

    # -- what is where ---------------------------------------------------------------------
    def target_point(self, frame: int, state: MotionState | None = None) -> np.ndarray:
        """The target's point (world mm) at ``frame``, without building any pieces."""
        state = state or self.state(frame)
        time_s = self.time_s(frame)
        guide_tip = self.guide.points(self.heart, state, self.rest, self.chest_motion(state), 1)[0]
        if self.target_kind == "catheter_end":
            return guide_tip
        if self.carrier is not None:
            return carrier_target(self.carrier, self.wire, self.heart, state, time_s)
        return self.wire.points(self.heart, state, time_s, None if self.guide.engaged else guide_tip)[-1]

    def content(self, frame: int, state: MotionState | None = None) -> FrameContent:
        """Every piece in the field at ``frame``, the target's point and the look-alike points."""
        state = state or self.state(frame)
        time_s = self.time_s(frame)
        chest = self.chest_motion(state)
        guide_points = self.guide.points(self.heart, state, self.rest, chest)
        kind = self.target_kind
        wire_points = None
        if self.wire is not None:
            wire_points = self.wire.points(self.heart, state, time_s, None if self.guide.engaged else guide_points[0])
        pieces: list[Piece] = []
        distractors: list[tuple[str, np.ndarray]] = []
        target = None
        if self.carrier is not None:
            carried, target, alike = carrier_pieces(self.carrier, self.wire, self.heart, state, time_s,
                                                    self.bolus.concentration(time_s, np.array([40.0]))[0])
            pieces += carried
            distractors += alike
        role = "target" if kind == "catheter_end" else "device"
        wall, lumen, tip = self.guide.parts(role)
        lumen_weight = self.bolus.in_catheter(time_s) * self.iodine_mu
        # The catheter's distal end is open and cut flat; its points run proximal to distal here.
        distal_last = guide_points[::-1]
        pieces.append(with_cut_end(wall, distal_last, self.step_mm))
        if lumen_weight > 0:
            lumen_piece = with_cut_end(lumen, distal_last, self.step_mm)
            lumen_piece.weights = lumen_piece.weights * lumen_weight
            pieces.append(lumen_piece)
        if self.guide.tip_mu > 0:
            tip_count = max(int(2.0 / self.step_mm), 2)
            pieces.append(with_cut_end(tip, distal_last[-tip_count:], self.step_mm))
        if kind == "catheter_end":
            target = guide_points[0]
        else:
            distractors.append(("catheter_end", guide_points[0]))
        if wire_points is not None:
            shaft, coil = self.wire.split(wire_points)
            coil_role = "target" if kind == "coil_tip" else "device"
            pieces.append(Piece(solid("wire_shaft", self.wire.radius, self.wire.shaft_mu, "device"), shaft,
                                arc_weights(shaft)))
            pieces.append(with_cut_end(solid("wire_coil", self.wire.radius, self.wire.coil_mu, coil_role), coil,
                                       self.step_mm))
            distractors.append(("coil_proximal_end", coil[0]))
            if kind == "coil_tip":
                target = wire_points[-1]
            else:
                distractors.append(("wire_tip", wire_points[-1]))
        for look in self.lookalikes:
            more, points = look.pieces(self.heart, state, self.rest, chest, time_s)
            pieces += more
            distractors += points
        return FrameContent(pieces, target, distractors)

    def target_track(self) -> tuple[np.ndarray, np.ndarray]:
        """Per frame, the target's pixel position (corner coordinates) and px per mm there."""
        points = np.stack([self.target_point(f) for f in range(self.frames)])
        projected = [self.camera.project(points[f], self.timeline.pan[f]) for f in range(self.frames)]
        return np.stack([uv for uv, _ in projected]), np.array([float(scale) for _, scale in projected])


# --- building a scene ------------------------------------------------------------------------
def _streams(seed: int, count: int) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in np.random.SeedSequence([int(seed), 0x4E1D]).spawn(count)]


def _heart(rng: np.random.Generator) -> Heart:
    long_axis = np.array([0.55, 0.45, -0.6]) + rng.normal(0, 0.12, 3)
    long_axis /= np.linalg.norm(long_axis)
    helper = np.cross(long_axis, [0.0, 0.0, 1.0])
    helper /= np.linalg.norm(helper)
    helper = rotation_about(long_axis, rng.uniform(0, 2 * np.pi)) @ helper
    third = np.cross(long_axis, helper)
    swing = rng.normal(0, 1, 3)
    swing = swing / np.linalg.norm(swing) * rng.uniform(4, 10)
    loop = np.cross(swing, long_axis)
    loop = loop / max(np.linalg.norm(loop), 1e-9) * rng.uniform(1.5, 4.5)
    return Heart(center=rng.normal(0, [12, 12, 18]), axes=np.array([rng.uniform(55, 70), rng.uniform(40, 50),
                                                                    rng.uniform(38, 48)]),
                 orientation=np.stack([long_axis, helper, third], axis=1),
                 long_shortening=float(rng.uniform(0.08, 0.15)), radial_shortening=float(rng.uniform(0.1, 0.18)),
                 twist=float(rng.choice([-1, 1]) * rng.uniform(0.1, 0.25)), swing=swing, loop=loop)


def _choose_path(rng: np.random.Generator, vessels: list[Vessel], minimum: float, exclude: int | None = None):
    candidates = []
    for index, vessel in enumerate(vessels):
        if index == exclude or vessel.parent is None and vessel.children and vessel.name == "LM":
            continue
        path = path_to_leaf(vessels, index)
        length = float(path["along"][-1] - path["along"][0])
        if length >= minimum:
            candidates.append((index, path, length))
    if not candidates:
        index = int(np.argmax([v.along[-1] for v in vessels]))
        return index, path_to_leaf(vessels, index)
    weights = np.array([length for _, _, length in candidates])
    pick = int(rng.choice(len(candidates), p=weights / weights.sum()))
    return candidates[pick][0], candidates[pick][1]


def _lookalike_kinds(rng: np.random.Generator, value: str) -> list[str]:
    if value in LOOKALIKE_KINDS:
        return [value]
    count = int(rng.integers(0, 2)) if value == "sparse" else int(rng.integers(3, 6))
    return [str(k) for k in rng.permutation(LOOKALIKE_KINDS)[:count]]


def _crossing_vessel(rng: np.random.Generator, scene: Scene, step: float) -> Vessel | None:
    """A vessel on the far side of the heart whose projection runs over the target's rest position."""
    uv, _ = scene.camera.project(scene.target_point(0, scene.rest), scene.rest.pan)
    hit = scene.heart.far_surface_point(scene.camera, uv, scene.rest)
    if hit is None:
        return None
    heading = rng.uniform(0, 2 * np.pi)
    radius = (rng.uniform(1.0, 1.7), rng.uniform(0.7, 1.1))
    forward = grow_vessel(rng, scene.heart, hit, heading, heading, 0.0, rng.uniform(20, 35), radius, step, 0.0, 2.0)
    backward = grow_vessel(rng, scene.heart, hit, heading + np.pi, heading + np.pi, 0.0, rng.uniform(20, 35),
                           radius[::-1], step, 0.0, 2.0)
    joined = {key: np.concatenate([backward[key][::-1], forward[key][1:]]) for key in forward}
    along = np.concatenate([[0.0], np.cumsum(np.full(len(joined["theta"]) - 1, step))]) + rng.uniform(40, 110)
    return Vessel(joined["theta"], joined["phi"], joined["height"], joined["radius"], along, None, "crossing")


def _frame_target(scene: Scene, rng: np.random.Generator) -> None:
    """Pan the table so that the target's course lies in the field; for ``exit=leaves`` pan it out."""
    size = scene.size
    track, _ = scene.target_track()
    centre = track.mean(axis=0)
    spread = track.max(axis=0) - track.min(axis=0)
    # The operator frames the heart and the region being treated: a point between the heart's
    # centre and the target's mean position goes near the middle, the target's course stays inside.
    heart_uv = scene.camera.project(scene.heart.center, scene.timeline.pan[0])[0]
    weight = rng.uniform(0.3, 0.7)
    middle = weight * heart_uv + (1 - weight) * centre
    aim = size / 2 + rng.uniform(-0.08, 0.08, 2) * size
    target_at = centre + (aim - middle)
    limit = np.maximum(size * 0.85 - spread, 0) / 2
    target_at = np.clip(target_at, size / 2 - limit, size / 2 + limit)
    pan = _pan_for_shift(scene, target_at - centre)
    base = np.tile(pan, (scene.frames, 1))
    scene.timeline = scene.timeline.with_pan(base)
    if scene.families["exit"] == "leaves":
        track, _ = scene.target_track()
        centre = track.mean(axis=0)
        # Towards the nearest edge, far enough that the whole beat's course leaves the field.
        gaps = np.array([centre[0], size - centre[0], centre[1], size - centre[1]])
        nearest = int(np.argmin(gaps))
        direction = np.array([[-1, 0], [1, 0], [0, -1], [0, 1]][nearest], float)
        reach = float(gaps[nearest] + spread[nearest // 2] / 2 + 0.04 * size)
        out = _pan_for_shift(scene, direction * reach) - pan
        start = int(rng.uniform(0.15, 0.55) * scene.frames)
        duration = max(int(rng.uniform(0.08, 0.2) * scene.frames), 2)
        # A quick pan: 8-14 px a frame at 512 px (about 40-60 mm/s at 15 frames/s), slowed (at most
        # twice) where it would move the target more than MAX_STEP_PX in a frame with the heart.
        ramp = max(int(reach / (rng.uniform(8.0, 14.0) * size / 512)), 2)
        back = rng.uniform() < 0.7
        frames = np.arange(scene.frames)
        for _ in range(3):
            up = np.clip((frames - start) / ramp, 0, 1)
            down = np.clip((frames - start - ramp - duration) / ramp, 0, 1) if back else np.zeros(scene.frames)
            profile = up * up * (3 - 2 * up) * (1 - down * down * (3 - 2 * down))
            scene.timeline = scene.timeline.with_pan(base + profile[:, None] * out[None, :])
            track, _ = scene.target_track()
            if np.linalg.norm(np.diff(track, axis=0), axis=1).max() <= MAX_STEP_PX * size / 512:
                break
            ramp = int(ramp * 1.4) + 1
        scene.notes["pan"] = {"start": start, "ramp_frames": ramp, "out_frames": duration, "returns": bool(back)}


def _pan_for_shift(scene: Scene, shift_px: np.ndarray) -> np.ndarray:
    """The table shift (mm) that moves the heart's centre by ``shift_px`` on the image."""
    point = scene.heart.center
    base = scene.timeline.pan[0]
    jacobian = np.zeros((2, 2))
    for axis in range(2):
        delta = np.zeros(2)
        delta[axis] = 1.0
        jacobian[:, axis] = scene.camera.project(point, base + delta)[0] - scene.camera.project(point, base)[0]
    return base + np.linalg.solve(jacobian, shift_px)


def _scale_motion(scene: Scene, rng: np.random.Generator, base_heart: Heart) -> dict:
    """Scale the heart's and the breath's amplitudes until the target's mean step is the drawn one."""
    low, high = _SPEED_PX[scene.families["motion"]]
    scale = scene.size / 512.0
    fps = 1000.0 / scene.frame_time_ms
    wanted = rng.uniform(low, high) * scale * 15.0 / fps
    cap = MAX_STEP_PX * scale
    gain = 1.0
    for _ in range(4):
        scene.heart = base_heart.scaled(gain)
        scene.motion_gain = gain
        track, _ = scene.target_track()
        steps = np.linalg.norm(np.diff(track, axis=0), axis=1) if scene.frames > 1 else np.zeros(1)
        mean, peak = float(steps.mean()), float(steps.max())
        if mean < 1e-6:
            break
        gain *= wanted / mean
        if peak * wanted / mean > cap:
            gain *= cap / (peak * wanted / mean)
        gain = float(np.clip(gain, 0.1, 3.5))
    scene.heart = base_heart.scaled(gain)
    scene.motion_gain = gain
    return {"wanted_mean_step_px": round(wanted, 2), "gain": round(gain, 3)}


def build_scene(seed: int, size: int, frames: int, families: dict[str, str]) -> Scene:
    (r_geometry, r_tree, r_devices, r_look, r_bolus, r_chest, r_detector, r_noise, r_text, r_motion) = _streams(seed, 10)
    scale_low, scale_high = _SPACING[1024 if size >= 1024 else 512][families["spacing"]]
    spacing = float(r_geometry.uniform(scale_low, scale_high))
    frame_time_ms = FRAME_TIMES_MS[families["fps"]]
    duration = frames * frame_time_ms / 1000.0
    primary, secondary = (float(r_geometry.uniform(*limits)) for limits in _VIEWS[families["view"]])
    camera = Camera(size, spacing, float(r_geometry.uniform(700, 800)), float(r_geometry.uniform(950, 1250)),
                    primary, secondary)
    heart = _heart(r_geometry)
    rate = float(r_geometry.uniform(*_HEART_RATE[families["heart_rate"]]))
    hold = r_geometry.uniform() < (0.15 if families["mode"] == "fluoro" else 0.7)
    timeline = Timeline.random(r_motion, frames, frame_time_ms / 1000.0, rate, bool(hold))
    rest = MotionState(0.0, 0.0, np.zeros(3), 0.0, np.zeros(2))
    step = float(max(0.4 * spacing, 0.05))

    vessels, ostium = build_tree(r_tree, heart, families["tree"], step)
    kind = families["target"]
    carried = kind in ("balloon_marker", "stent_end", "microcatheter_tip")
    target_index, path = _choose_path(r_devices, vessels, 90.0 if carried else 60.0)
    track = Track.along_vessel(r_devices, heart, path, step)
    engaged = r_devices.uniform() < (0.6 if kind == "catheter_end" else 0.9)
    guide = build_guide(r_devices, heart, ostium, track, rest, step, engaged)
    wire = carrier = None
    length = track.length
    if kind == "coil_tip":
        wire = random_wire(r_devices, track, duration, step, 30.0, length - 20.0, 0.5)
    elif kind == "catheter_end":
        if r_devices.uniform() < 0.6:
            wire = random_wire(r_devices, track, duration, step, 20.0, length - 10.0, 0.3)
    else:
        wire = random_wire(r_devices, track, duration, step, length - 30.0, length - 5.0, 0.1)
        carrier = random_carrier(r_devices, kind, track, duration, 15.0, length - 40.0)
    bolus = Bolus.random(r_bolus, families["contrast"], families["bolus"], duration, 60.0 / rate)

    kinds = _lookalike_kinds(r_look, families["lookalikes"])
    other_track = None
    if "other_wire" in kinds:
        _, other = _choose_path(r_look, vessels, 50.0, exclude=target_index)
        other_track = Track.along_vessel(r_look, heart, other, step)
    half_field = 0.5 * size * spacing
    lookalikes = build_lookalikes(r_look, kinds, heart, rest, other_track, duration, step, half_field)

    scene = Scene(seed=int(seed), size=size, frames=frames, families=dict(families), spacing_mm=spacing,
                  frame_time_ms=float(frame_time_ms), box_px=float(r_geometry.uniform(10, 14) * size / 512),
                  step_mm=step, camera=camera, heart=heart, timeline=timeline, motion_gain=1.0, rest=rest,
                  chest_share=float(r_geometry.uniform(0.25, 0.5)), vessels=vessels, bolus=bolus,
                  iodine_mu=float(r_bolus.uniform(0.25, 0.4)), guide=guide, wire=wire, carrier=carrier,
                  lookalikes=lookalikes, noise_rng=r_noise, text_rng=r_text)
    scene.notes["lookalike_kinds"] = kinds
    scene.notes["heart_rate_bpm"] = round(rate, 1)
    scene.notes["breath_hold"] = bool(hold)
    scene.notes["guide_engaged"] = bool(engaged)
    scene.notes["target_vessel"] = vessels[target_index].name
    scene.notes["wire"] = wire is not None
    base_heart = heart
    scene.notes["motion"] = _scale_motion(scene, r_motion, base_heart)
    _frame_target(scene, r_motion)
    if families["crossing"] == "yes":
        crossing = _crossing_vessel(r_tree, scene, step)
        if crossing is not None:
            scene.vessels.append(crossing)
        scene.notes["crossing_vessel"] = crossing is not None
    scene.reflux = float(r_bolus.uniform(0.1, 0.5) if families["contrast"] == "dense" and r_bolus.uniform() < 0.5 else 0.0)

    track_uv, _ = scene.target_track()
    heart_uv, _ = camera.project(scene.heart.center, scene.timeline.pan[0])
    scene.chest = build_chest(r_chest, size, spacing, track_uv.mean(axis=0), families["background"], heart_uv)
    scene.detector = Detector.random(r_detector, families, size, spacing)
    scene.opening, scene.beam, scene.field_notes = field_and_beam(r_detector, families["field"], families["vignetting"],
                                                                  size, spacing)
    if families["mode"] == "dsa":
        gated = r_detector.uniform() < 0.5
        contraction = float(timeline.contraction[0]) if gated else float(r_detector.uniform(0, 1))
        first = scene.state(0)
        scene.mask_state = MotionState(contraction, contraction, first.respiration + r_detector.normal(0, 1.5, 3),
                                       first.tilt, first.pan)
        scene.notes["mask_gated"] = bool(gated)
    return scene
