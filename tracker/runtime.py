"""The Siamese tip tracker: a thin search around the network (pysot's base_tracker split).

Per frame, on the working frame (a frame larger than ``working_size`` is shrunk to it, so that
every length is in 512 px units):

1. predict: where the surroundings of the last position moved to (normalised cross-correlation,
   ``context_size``): the heart moves the device and its surroundings together; else the last
   position plus part of the last step;
2. search: the network's maps over a ``search_size`` crop at the prediction, as it is and mirrored
   (``mirror_average``), weighed by the case filter's answer (``case_weight``, tracker/case_filter.py:
   a filter fitted on this case's views of its target), under a cosine window; the peak's centre is the score-weighted mean of the
   regressed centres around it, the box keeps the init box's size;
3. state: a peak too weak, or too far without a very strong score, loses the target; a lost target's
   last position is carried with its surroundings, and after ``redetect_after`` frames a 3 x 3 scan
   of search crops around it looks for a peak strong enough to take it back;
4. answer: on a shrunk frame, refined in a crop of the native frame; the confidence is a logistic
   fit stored with the weights (``confidence_features``) of the peak score, the strongest rival
   peak of the search map, how much the answer looks like the init frame's target (NCC of
   its box and a few px around) and the case filter's answer there: the network scores any device
   end highly, the pixels and features of this target tell a look-alike apart.

Template memory (``remember``): trusted frames of the same case add templates; the template is the
init frame's blended with their mean (``memory_weight``), and views of the case filter, so a run
knows the target's look over the whole case. The settings (tracker/settings.py) come from the weights file, saved there with the
calibration fitted under them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import torch

from annotations.boxes import Box
from tracker.base import TemplateMemory, Tracker, clip_center, shrink, working_scale
from tracker.baselines.ncc import TemplateMatcher
from tracker.case_filter import SHIFTS_PX, CaseFilter
from tracker.models.fuse import fuse_batchnorm
from tracker.models.mirror import MirrorAverage
from tracker.models.onnx_runtime import OnnxNetwork, exportable
from tracker.models.siamese import decode
from tracker.models.weights import load_weights
from tracker.training.processing import crop_transform, warp_crop

TRACKED, LOST = "tracked", "lost"
TEMPLATE_CACHE = 64  # template crops whose features are kept
LIKENESS_CONTEXT = 4  # px around the init box compared with each answer
RIVAL_CELLS = 3  # map cells around the peak that are the peak itself, not a rival
_RING = ((-1, -1), (1, 1), (1, -1), (-1, 1), (0, -1), (0, 1), (-1, 0), (1, 0))  # the scan's crops around its centre
CONFIDENCE_FEATURES = ("score", "rival", "likeness", "case")  # what the stored logistic fit weighs (see confidence_features)


@dataclass(frozen=True)
class Peak:
    center: tuple[float, float]  # working px
    score: float  # raw, in [0, 1]
    rival: float = 0.0  # the best raw score of the map away from the peak
    case: float = 0.0  # the case filter's answer at the peak (0 without a filter)


class SiameseTracker(Tracker, TemplateMemory):
    name = "siamese"

    def __init__(self, weights: str | None = None, device: str = "cpu", num_threads: int | None = 1,
                 settings: Mapping[str, Any] | None = None, backend: str = "auto") -> None:
        """``settings``: overrides of the weights file's settings (the calibration was fitted under
        the file's own; ``settings_changed`` says when they differ). ``backend``: "onnxruntime"
        runs the search crops in onnxruntime (CPU only, about four times faster a crop than eager
        PyTorch for this small network), "torch" in PyTorch, "auto" the first where it can."""
        if num_threads is not None and str(device).startswith("cpu"):
            torch.set_num_threads(num_threads)
        self.device = torch.device(device)
        loaded = load_weights(weights, self.device)
        self.network = fuse_batchnorm(loaded.network.eval())
        if backend not in ("auto", "onnxruntime", "torch"):
            raise ValueError(f"backend must be 'auto', 'onnxruntime' or 'torch', not {backend!r}")
        if backend == "auto":
            backend = "onnxruntime" if self.device.type == "cpu" and exportable(self.network) else "torch"
        if backend == "onnxruntime" and self.device.type != "cpu":
            raise ValueError(f"the onnxruntime backend runs on the CPU only, not on {device!r}")
        self.backend = backend
        self._threads = num_threads
        self.config = loaded.config
        self.calibration = loaded.calibration
        self.card_settings = loaded.settings
        self.settings = loaded.settings.merged(settings or {}, "the tracker's settings")
        self.weights_path = loaded.path
        self._version = f"siamese-{loaded.config.model.name}-{loaded.sha256[:12]}"
        self._sha256 = loaded.sha256
        self._inferences: dict[bool, object] = {}
        self.stride = self.config.model.fuse_stride
        self._windows: dict[int, np.ndarray] = {}
        self._templates: dict[bytes, torch.Tensor] = {}
        self._init_template: torch.Tensor | None = None
        self._memory: list[torch.Tensor] = []
        self._native_init: torch.Tensor | None = None
        self._native_memory: list[torch.Tensor] = []
        self._case_views: list[tuple[np.ndarray, tuple[float, float]]] = []  # working frame, target centre
        self._case_filter: CaseFilter | None = None
        self._case_fits: dict[tuple, CaseFilter] = {}  # views' keys -> filter: propose fits each case once
        self._view_features: dict[bytes, torch.Tensor] = {}
        self._crops_seen: dict[bytes, tuple[dict[str, np.ndarray], np.ndarray | None]] = {}
        self.state = TRACKED
        self.frames_lost = 0
        self.last_score = 0.0
        self.last_rival = 0.0
        self.last_likeness = 0.0
        self.last_case = 0.0
        self.scale = 1.0  # frame px per working px (set at init)
        if backend == "onnxruntime":
            self._inference(self.settings.mirror_average)  # builds the graph now rather than at the first crop
            self._inferences[self.settings.mirror_average].prepare(self.settings.search_size)

    @property
    def model_version(self) -> str:
        return self._version

    @property
    def settings_changed(self) -> bool:
        """Whether the settings differ from those the stored confidence was fitted under."""
        return self.settings != self.card_settings

    @property
    def lost(self) -> bool:
        return self.state == LOST

    # --- interface ----------------------------------------------------------------------
    @torch.inference_mode()
    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = _check_frame(frame)
        self.scale = working_scale(frame.shape, self.settings.working_size)
        working_frame, working_box = shrink(frame, self.scale), box.scaled(1.0 / self.scale)
        self._init_template = self._template(working_frame, working_box.center)
        self._memory, self._native_memory = [], []
        self._case_views = [(working_frame, working_box.center)]
        self._case_filter = self._fit_case_filter() if self.settings.case_weight else None
        self._native_init = self._native_template(frame, box)
        self._init_look = TemplateMatcher(working_frame, working_box, context=LIKENESS_CONTEXT)
        self.box_size = (working_box.width, working_box.height)
        self.center = self.previous_center = self.held_center = working_box.center
        self.state, self.frames_lost, self.last_score, self.last_rival, self.last_likeness = TRACKED, 0, 1.0, 0.0, 1.0
        self.last_case = 1.0 if self._case_filter is not None else 0.0
        self._previous_frame = working_frame

    @torch.inference_mode()
    def remember(self, frame: np.ndarray, box: Box) -> None:
        """Another view of the target (a trusted frame of the same case) for the template."""
        if self._init_template is None:
            raise RuntimeError("init() must be called before remember()")
        frame = _check_frame(frame)
        working_frame, center = shrink(frame, self.scale), box.scaled(1.0 / self.scale).center
        self._memory.append(self._template(working_frame, center))
        self._case_views.append((working_frame, center))
        self._case_filter = None
        native = self._native_template(frame, box)
        if native is not None:
            self._native_memory.append(native)

    @torch.inference_mode()
    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        if self._init_template is None:
            raise RuntimeError("init() must be called before update()")
        frame = _check_frame(frame)
        working_frame = shrink(frame, self.scale)
        if self.settings.case_weight and self._case_filter is None:
            self._case_filter = self._fit_case_filter()
        center, score = self._step(working_frame)
        self.last_likeness = float(self._init_look.match(working_frame, center, radius=0).score)
        box = Box.from_center(*center, *self.box_size).scaled(self.scale)
        if self.scale != 1.0 and self._native_init is not None and self.state == TRACKED:
            box = self._refine(frame, box)
        return clip_center(box, frame.shape), self.calibrate(score, self.last_rival, self.last_likeness,
                                                                  self.last_case)

    # --- one frame, in working px -----------------------------------------------------------
    def _step(self, frame: np.ndarray) -> tuple[tuple[float, float], float]:
        settings = self.settings
        self._crops_seen = {}  # this frame's working crops: a lost frame's scan starts where its search was
        previous_frame, self._previous_frame = self._previous_frame, frame
        if self.state == LOST:
            self._carry_held(previous_frame, frame)
            predicted = self.held_center
        else:
            velocity = (self.center[0] - self.previous_center[0], self.center[1] - self.previous_center[1])
            predicted = (self.center[0] + settings.velocity_gain * velocity[0],
                         self.center[1] + settings.velocity_gain * velocity[1])
            if settings.context_size:
                predicted = self._surroundings_moved(previous_frame, frame, self.center) or predicted
        peak = self._search(frame, predicted, settings.search_size, settings.window_influence)
        reach = settings.max_jump_px + settings.jump_growth_px * self.frames_lost
        if self._plausible(peak, predicted, reach):
            return self._accept(peak)
        if self.state == TRACKED:  # lost from this frame on: the last position is held
            self.held_center = self.center
            self._carry_held(previous_frame, frame)
        self.state = LOST
        self.frames_lost += 1
        if self.frames_lost >= settings.redetect_after:
            found = self._redetect(frame, reach + settings.jump_growth_px)
            if found is not None:
                return self._accept(found)
        self.center = self.previous_center = self.held_center
        # Lost: the answer is the held position, which no filter found; the peak searched is not it.
        self.last_score, self.last_rival, self.last_case = min(peak.score, settings.lost_score), peak.rival, 0.0
        return self.held_center, self.last_score

    def _accept(self, peak: Peak) -> tuple[tuple[float, float], float]:
        self.previous_center = self.held_center if self.state == LOST else self.center
        self.center = self.held_center = peak.center
        self.state, self.frames_lost, self.last_score, self.last_rival = TRACKED, 0, peak.score, peak.rival
        self.last_case = peak.case
        return peak.center, peak.score

    def _plausible(self, peak: Peak, predicted: tuple[float, float], reach: float) -> bool:
        """Strong enough, and within reach of the prediction unless very strong. Taking a lost
        target back needs ``redetect_score``: weak look-alikes must not capture a hidden one."""
        settings = self.settings
        floor, strong = ((settings.redetect_score, settings.lost_jump_score) if self.state == LOST
                         else (settings.lost_score, settings.jump_score))
        if peak.score < floor:
            return False
        jump = math.hypot(peak.center[0] - predicted[0], peak.center[1] - predicted[1])
        return jump <= reach or peak.score >= strong

    def _redetect(self, frame: np.ndarray, reach: float) -> Peak | None:
        """The best plausible peak of ``redetect_crops`` search crops of a 3 x 3 scan around the held
        position: its centre, and the ring's crops in turn, so a lost frame's cost stays bounded."""
        size, count = self.settings.search_size, self.settings.redetect_crops
        spacing = max(1.0, (self.settings.redetect_size - size) / 2)
        x, y = self.held_center
        first = (self.frames_lost - self.settings.redetect_after) * (count - 1)
        offsets = [(0, 0)] + [_RING[(first + k) % len(_RING)] for k in range(min(count - 1, len(_RING)))]
        candidates = [self._search(frame, (x + dx * spacing, y + dy * spacing), size, 0.0) for dx, dy in offsets]
        plausible = [peak for peak in candidates if self._plausible(peak, self.held_center, reach)]
        return max(plausible, key=lambda peak: peak.score) if plausible else None

    def _carry_held(self, previous_frame: np.ndarray, frame: np.ndarray) -> None:
        if self.settings.context_size:
            self.held_center = self._surroundings_moved(previous_frame, frame, self.held_center) or self.held_center

    def _surroundings_moved(self, previous_frame: np.ndarray, frame: np.ndarray,
                            center: tuple[float, float]) -> tuple[float, float] | None:
        """Where the ``context_size`` px around ``center`` moved to; None for a flat patch or a weak match."""
        side = float(self.settings.context_size)
        surroundings = TemplateMatcher(previous_frame, Box.from_center(*center, side, side), context=0)
        if float(surroundings.template.std()) < 2.0:  # a flat patch matches anything
            return None
        match = surroundings.match(frame, center, radius=self.settings.context_reach)
        return match.center if match.score >= self.settings.context_min_score else None

    def _refine(self, frame: np.ndarray, box: Box) -> Box:
        """``box`` (frame px) moved to the network's peak in a crop of the native frame, when near and
        strong: tracking holds at the working scale, precision comes from the native pixels."""
        settings = self.settings
        peak = self._search(frame, box.center, settings.refine_size, settings.window_influence,
                            self._blend(self._native_init, self._native_memory))
        near = math.hypot(peak.center[0] - box.center[0], peak.center[1] - box.center[1]) <= settings.refine_near_px
        if near and peak.score >= settings.refine_min_score:
            return Box.from_center(*peak.center, box.width, box.height)
        return box

    def _fit_case_filter(self) -> CaseFilter:
        """The case filter of the views seen (init and remembered), fitted once per set of views."""
        size = self.settings.search_size
        crops = []
        for frame, (x, y) in self._case_views:
            for dx, dy in SHIFTS_PX:
                center = (float(round(x + dx)), float(round(y + dy)))
                crop = warp_crop(frame, crop_transform(center, size), size)
                crops.append((crop, (size / 2.0 + x - center[0], size / 2.0 + y - center[1])))
        key = tuple(sorted(hash(crop.tobytes()) for crop, _ in crops))
        if key not in self._case_fits:
            fitted = CaseFilter(self.stride)
            for crop, target in crops:
                fitted.add(self._crop_features(crop), target)
            fitted.fit()
            if len(self._case_fits) >= TEMPLATE_CACHE:
                self._case_fits.pop(next(iter(self._case_fits)))
            self._case_fits[key] = fitted
        return self._case_fits[key]

    def _crop_features(self, crop: np.ndarray) -> torch.Tensor:
        key = crop.tobytes()
        if key not in self._view_features:
            if len(self._view_features) >= 4 * TEMPLATE_CACHE:
                self._view_features.pop(next(iter(self._view_features)))
            self._view_features[key] = self.network.features(self._tensor(crop))
        return self._view_features[key]

    # --- the network ------------------------------------------------------------------------
    def calibrate(self, score: float, rival: float = 0.0, likeness: float = 0.0, case: float = 0.0) -> float:
        """The stored confidence fit: logistic in ``confidence_features`` (a Platt fit of older weights
        files weighs the score alone); the raw score where the weights carry none."""
        calibration = self.calibration or {}
        if "weights" in calibration:
            names, weights = calibration["features"], calibration["weights"]
        elif "a" in calibration:
            names, weights = ["score"], [calibration["a"]]
        else:
            return float(min(max(score, 0.0), 1.0))
        values = confidence_features(score, rival, likeness, case)
        z = calibration.get("bias", calibration.get("b", 0.0)) + sum(w * values[n] for n, w in zip(names, weights))
        return float(1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0))))

    def _inference(self, mirror: bool):
        if mirror not in self._inferences:
            network = MirrorAverage(self.network) if mirror else self.network
            key = self._sha256 + (":mirror" if mirror else "")  # one graph a network
            self._inferences[mirror] = (OnnxNetwork(network, key, self._threads)
                                        if self.backend == "onnxruntime" else network)
        return self._inferences[mirror]

    def _template(self, frame: np.ndarray, center: tuple[float, float]) -> torch.Tensor:
        """The template features of the crop around ``center``, kept for the crops seen lately:
        propose shows every run of a case the same trusted frames."""
        size = self.config.model.template_size
        crop = warp_crop(frame, crop_transform(center, size), size)
        key = crop.tobytes()
        if key not in self._templates:
            if len(self._templates) >= TEMPLATE_CACHE:
                self._templates.pop(next(iter(self._templates)))
            self._templates[key] = self._inference(self.settings.mirror_average).template(self._tensor(crop))
        return self._templates[key]

    def _native_template(self, frame: np.ndarray, box: Box) -> torch.Tensor | None:
        if self.scale == 1.0 or not self.settings.refine_size:
            return None
        return self._template(frame, box.center)

    def _blend(self, first: torch.Tensor, memory: list[torch.Tensor]) -> torch.Tensor:
        if not memory or not self.settings.memory_weight:
            return first
        weight = self.settings.memory_weight
        return (1.0 - weight) * first + weight * torch.stack(memory).mean(dim=0)

    def _tensor(self, crop: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(crop).to(self.device)[None, None]

    def _window(self, grid: int) -> np.ndarray:
        if grid not in self._windows:
            hann = np.hanning(grid + 1)[:grid]  # peak at index grid/2: the crop centre's cell
            self._windows[grid] = np.outer(hann, hann).astype(np.float32)
        return self._windows[grid]

    def _search(self, frame: np.ndarray, center: tuple[float, float], size: int, window_influence: float,
                template: torch.Tensor | None = None) -> Peak:
        """The peak of the network's maps over a ``size`` crop around ``center`` (frame coordinates)."""
        height, width = frame.shape
        center = (min(max(center[0], 0.0), float(width)), min(max(center[1], 0.0), float(height)))
        matrix = crop_transform((float(round(center[0])), float(round(center[1]))), size)
        crop = warp_crop(frame, matrix, size)
        working = template is None  # a crop of the working frame, where the case filter answers
        if working:
            template = self._blend(self._init_template, self._memory)
        key = crop.tobytes() if working else None
        if key is not None and key in self._crops_seen:
            cells, case = self._crops_seen[key]
        else:
            outputs = self._inference(self.settings.mirror_average).track(template, self._tensor(crop))
            cells = {name: value[0].float().cpu().numpy() for name, value in decode(outputs, self.stride).items()}
            case = (self._case_filter.response(outputs["features"])
                    if working and self.settings.case_weight and self._case_filter is not None else None)
            if key is not None:
                self._crops_seen[key] = (cells, case)
        score = cells["score"]
        grid = score.shape[0]
        weighed = score if case is None else score * (1.0 - self.settings.case_weight + self.settings.case_weight * case)
        penalised = weighed * (1.0 - window_influence) + self._window(grid) * window_influence
        row, col = np.unravel_index(int(np.argmax(penalised)), penalised.shape)
        rows, cols = slice(max(row - 1, 0), min(row + 2, grid)), slice(max(col - 1, 0), min(col + 2, grid))
        weights = score[rows, cols] / max(float(score[rows, cols].sum()), 1e-12)
        cx = float((cells["cx"][rows, cols] * weights).sum()) - matrix[0, 2]
        cy = float((cells["cy"][rows, cols] * weights).sum()) - matrix[1, 2]
        away = score.copy()
        away[max(row - RIVAL_CELLS, 0):row + RIVAL_CELLS + 1, max(col - RIVAL_CELLS, 0):col + RIVAL_CELLS + 1] = 0.0
        return Peak((cx, cy), float(score[row, col]), float(away.max()), 0.0 if case is None else float(case[row, col]))


def confidence_features(score: float, rival: float, likeness: float, case: float = 0.0) -> dict[str, float]:
    """What the confidence fit weighs: the logits of the peak and rival scores, the NCC in [-1, 1]
    and the case filter's answer in [0, 1]."""
    def logit(value: float) -> float:
        value = min(max(value, 1e-6), 1.0 - 1e-6)
        return math.log(value / (1.0 - value))

    return {"score": logit(score), "rival": logit(rival), "likeness": float(likeness), "case": float(case)}


def _check_frame(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"expected a 2-D grey frame, got shape {frame.shape}")
    if frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 frame, got {frame.dtype}")
    return frame

