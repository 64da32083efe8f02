"""The Siamese tip tracker: the network behind a search policy made for tiny, fast tips.

Crop and post-processing are kept apart from the network (pysot's base_tracker), so one
network serves several policies:

- working scale: a frame larger than ``working_size`` (512 px) is shrunk to it first (a
  1024 px run by half, cv2.INTER_AREA), because the network was trained on 512 px runs and
  every length below is in 512 px units; boxes are answered in the frame's own pixels, each
  refined in a small crop of the native frame (``refine_size``) with a template cut from the
  native init frame, since the shrunk frame holds half the pixels;
- search region: a ``search_size`` crop (96 px, the training crop: the tip may be up to
  ~40 px from the crop centre, and moves up to ~22 px a frame) of the working frame
  around the predicted position, cut as a plain pixel-aligned slice;
- motion prior: a cosine (Hann) window over the response map, mixed in with
  ``window_influence``, centred where the surroundings of the last position moved to
  (``motion_context_size``, 64 px matched by normalised cross-correlation: the heart moves the
  wire, the vessels and the tip together), or, where they give no match, on a
  constant-velocity prediction;
- a weak peak astray: a peak under ``weak_score`` (the tip hidden by a contrast-filled vessel
  scores 0.2-0.6 where a seen tip scores 0.8-0.95) that lies more than ``weak_reach_px`` from
  where the surroundings moved is not taken; the track follows the surroundings for that frame
  (and reports the weak score's confidence), so that a hidden tip's position does not drift onto
  whatever the network finds beside it before the loss is declared (where the surroundings give no
  match, the peak goes unchecked; ``weak_reach_without_match``, off, holds it to the prediction);
- a rival scored at the centre (off by default, ``rival_score``): the network scores a tip away from
  the search crop's centre lower than a look-alike at the centre, so a track that settled on a
  look-alike while the tip was hidden can hold it after the tip is back in view; the strongest other
  peak of the search is then searched again in a crop centred on it, and takes the track when it
  scores clearly better there than the accepted peak does in a crop centred on it;
- sub-pixel position: the score-weighted mean of the regressed centres of the peak cell
  and its eight neighbours; the box size stays the init box's (a 12 px tip's size is
  better known from the annotation than from a regression on one frame);
- the reader's convention (off by default, ``box_offset_max_px``): readers centre a box on
  the tip or a few px proximal of it, and the network follows about half of such a shift in
  the template; the rest, the offset of the confirmed box from the network's own peak on the
  init frame, can be added to every answer;
- pixel corners: boxes in and out are in pixel-corner coordinates (pixel i spans [i, i + 1), as
  LabelMe and the crops count); a network that learnt labels ``train.label_offset_px`` up and left
  of the tip (0.5 for the synthetic labels of before stop 37; 0 for the shipped one since stop 38)
  tracks in its own convention, and that offset is taken off the init box and added to each answer;
- confidence: the peak's score mapped through a Platt calibration fitted on held-out
  synthetic runs, P(centre error <= 2 px), stored with the weights;
- target loss: a peak score under ``lost_score``, or a jump beyond what the heart moves a
  tip in one frame (``max_jump_px``) without a very strong score, counts as lost: the last
  confident position is held and carried frame by frame with its surroundings (the
  ``context_size`` px around it found again by normalised cross-correlation: the heart
  moves the wire, the vessels and the hidden tip together), and the reach of a peak that may
  take the track back grows by ``jump_growth_px`` a lost frame (a peak beyond it takes the track
  back when it scores ``lost_jump_score``, as a seen tip does); from the second such frame on,
  a re-detection runs over a wider region (``redetect_size``, 256 px) around the last
  confident position, by default as a 3 x 3 scan of search-size crops (the crop size the
  network was trained on; one larger crop is the alternative); while lost, every frame is searched that way and the last
  confident position is reported with a low confidence;
- the coil's distal end: the network often takes the radiopaque coil's other end, or a
  point along the coil, for the tip; after each accepted peak a walk along the coil in the
  direction the tip pointed (tracker/coil.py) proposes the coil's distal end, and the
  network's peak there takes the track when it scores at least half as well; the coil's proximal
  end, walked from each accepted tip, is carried to the next frame's prediction and ignored by
  that frame's searches (``coil_end_mask_px``), and a lost tip found again at a coil's end is
  moved to the coil's other end when that end lies nearer the held position (``refind_coil_end``);
- known distractors: the network's other strong peaks over the re-detection region at
  ``init`` (the catheter's tip, a branching) are followed through the run by their
  surroundings, and the searches made while the tip is lost ignore them, so that a lost tip
  is not re-detected on the catheter's tip (tracker/distractors.py);
- ``forward_backward`` tracks between two confirmed frames in both directions and
  reports per frame both estimates, their disagreement and a blended box;
- what runs the crops (``backend``): on the CPU, the network's graph in onnxruntime
  (tracker/models/onnx_runtime.py; a quarter of PyTorch's eager time for this small network),
  else PyTorch; with ``mirror_average`` (on), the mean of the network and its mirror image.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import torch

from annotations.boxes import Box
from tracker.base import WORKING_SIZE, Tracker, clip_center, shrink, working_scale
from tracker.baselines.ncc import TemplateMatcher
from tracker.coil import (CoilImage, CoilShape, CoilWalkPolicy, distal_end, follow, length_tolerance, measure,
                          other_end, proximal_end)
from tracker.distractors import DistractorPolicy, Distractors
from tracker.models.fuse import fuse_batchnorm
from tracker.models.mirror import MirrorAverage
from tracker.models.onnx_runtime import OnnxNetwork, exportable
from tracker.models.siamese import decode, normalise_crop
from tracker.models.weights import load_weights
from tracker.training.processing import crop_transform, warp_crop


@dataclass
class SearchPolicy:
    search_size: int | None = 96  # px; None: the model config's search_size. 96 is the
    # training crop size and covers +-40 px of motion (the tip moves up to ~22 px a frame)
    window_influence: float = 0.5
    velocity_gain: float = 0.5  # share of the last displacement added to the crop centre
    # (systole moves the tip tens of px in one direction over a few frames)
    lost_score: float = 0.12  # raw peak score under which the target counts as lost
    max_jump_px: float = 30.0  # farther from the prediction than this (the tip moves <= ~22 px a
    # frame) a peak is taken only when its score reaches confident_jump_score: a noisy frame
    # or a hidden tip must not hand the track to the other end of the wire
    jump_growth_px: float = 5.0  # the reach grows by this per frame the target stays lost (the
    # held position moves with its surroundings, context_size, so the reach need not cover the
    # heart's motion; 15 px, right for a position held still, lets look-alikes far away take it)
    confident_jump_score: float = 0.97
    lost_jump_score: float = 0.90  # the same while the target is lost (known distractors masked):
    # a seen tip scores 0.9-0.95, and a lost tip found again beyond the reach (it moved on while
    # held) scores so too. At 0.97 such re-detections were refused: 384 held-out runs 1.60 ->
    # 1.51 % failed frames. The tracked frames keep 0.97 (a catheter's tip beyond the reach scores 0.9)
    redetect_after: int = 2  # frames lost before the wider scan (a brief occlusion is held)
    redetect_mode: str = "tiles"  # "tiles": a 3x3 scan of search-size crops; "wide": one larger crop
    redetect_size: int = 256  # px, the wide crop, or the span the tiles cover
    redetect_accept: float = 0.6  # a lost tip's re-acquisition (the first search or the re-detection)
    # needs this score. 0.5 before stop 22: on 960 seen runs the re-acquisitions that took a
    # look-alike scored a median 0.81 (0.53-0.68 for a quarter of them), the right ones 0.90 (10 %
    # under 0.77); on 1000 fresh runs (seeds 70000-70999, declared before they were made) 0.6 failed
    # 2699 frames against 2777, 9 runs better and 5 worse. 0.4 and a 0.6 tried with earlier networks
    # were worse or mixed (tracker/weights/HISTORY.md)
    neighbourhood: int = 1  # cells around the peak averaged for the sub-pixel centre
    context_size: int | None = 64  # px around the held position that carry it along while the
    # target is lost; None: hold it still. 64 px of surroundings predict the tip's next position
    # within 1.7 px on average on 24 synthetic runs (half the last step, the velocity prior: 6.4
    # px). Alone it did not lower the failures (3.8 -> 4.8 % on seeds 9700-9747); with the
    # motion context below and a reach that grows by jump_growth_px = 5 instead of 15 px a lost
    # frame, it does (336 runs: 4.07 -> 3.16 %)
    motion_context_size: int | None = 64  # px; while the tip is tracked, the crop (and the motion
    # window) is centred where the surroundings of its last position moved to (normalised
    # cross-correlation within context_reach), not on the constant-velocity prediction: the heart
    # moves the wire, the vessels and the tip together, by up to ~30 px in one frame, and a window
    # centred behind a fast tip hands the track to a look-alike beside it. None: velocity only
    context_reach: int = 32  # px the surroundings may move in one frame
    context_min_score: float = 0.5  # a weaker match of the surroundings leaves the position held
    weak_score: float | None = 0.5  # a peak under this (a hidden tip's score, 0.2-0.6) lying more
    # than weak_reach_px from where the surroundings moved is not taken: the track follows the
    # surroundings for that frame. None: any peak over lost_score within max_jump_px is taken.
    # Declaring such a frame lost instead was worse (the wider re-detection then found look-alikes).
    # 0.7 (against a drift onto look-alikes on peaks of 0.5-0.8 while the tip is too dark): on 1000
    # fresh runs (162000-162999, declared beforehand) 2099 -> 2115 failed frames, 17 runs better, 15 worse
    weak_reach_px: float = 8.0
    weak_reach_without_match: bool = False  # where the surroundings give no match (a flat, dark patch: a
    # tip too dark to see; a weak match), a weak peak is held to weak_reach_px of the prediction instead;
    # off, such a peak goes unchecked (166239: two too-dark frames, 25 px a frame on peaks of 0.42-0.53,
    # then a look-alike 63 px off for 28 frames; held, no failed frame). Off: on 1000 fresh runs
    # (167060-168059, declared beforehand) 2082 -> 2131 failed frames, 6 runs better, 9 worse, one of
    # them 2 -> 67 (tracker/weights/HISTORY.md, stop 33)
    rival_score: float | None = None  # None: off. On a tracked frame, the strongest other local maximum
    # of the main search's score map (at least rival_min_score, more than rival_min_px from the accepted
    # peak, not a known distractor) is searched again in a crop centred on it, and so is the accepted
    # peak; the rival takes the track when its centred score reaches rival_score and beats the accepted
    # peak's centred score by rival_margin. The network scores a tip away from the crop's centre lower
    # than a look-alike at the centre: in 475 frames of stop 27's lost runs where the track held a
    # look-alike and the tip was the other peak, the medians were 0.82 (look-alike) and 0.78 (tip) in the
    # search crop, 0.88 and 0.92 each centred. Off: at 0.9, on 1000 fresh runs (150000-150999, declared
    # beforehand) 1825 -> 2125 failed frames, 38 runs better, 66 worse; the look-alikes that score 0.9
    # centred (the catheter's tip while the tip is hidden, a vessel's edge) take as many tracks as it gives back
    rival_margin: float = 0.05
    rival_min_score: float = 0.4
    rival_min_px: float = 8.0
    mirror_average: bool = True  # each crop tracked as it is and mirrored left-right, the raw maps
    # averaged (tracker/models/mirror.py): a look-alike that outscores the tip in a crop often does not in
    # its mirror image. Twice the network's cost a crop. Declared and checked twice on 1000 fresh runs:
    # 165200-166199, 1932 -> 1404 failed frames (99 runs better, 53 worse), and 168060-169059, 1869 -> 1464
    # (84 better, 61 worse); on 200 more (166200-166399) 409 -> 422 (tracker/weights/HISTORY.md, stops 31,
    # 32 and 35). The confidence is fitted with it on; turned off, refit it: python -m benchmarks.release
    # --recalibrate
    coil_walk: CoilWalkPolicy | None = field(default_factory=CoilWalkPolicy)  # None: off. After
    # each accepted peak, walk along the coil to its distal end (tracker/coil.py): the peak
    # often lies on the coil's proximal end or along the coil
    coil_accept_share: float = 0.5  # the network's peak at the coil's end must score this share
    # of the accepted peak's score (and coil_accept_score) to move the track there. 0.25 and 0.15
    # made three of 384 held-out runs better and none worse, but on the clinical run p1 the walk
    # then went along the contrast filling the vessel beyond the catheter's end, and the track with
    # it; moving without the network's peak there was worse (2.28 % failed frames against 1.60)
    coil_accept_score: float = 0.25
    coil_near_px: float = 6.0  # and lie this close to where the walk ended
    coil_end_mask_px: float | None = 10.0  # None: off. On tracked frames the cells within this of
    # the coil's proximal end (walked from the last tip, carried to this frame's prediction) are
    # ignored: the network scores that end like the tip, often higher (run 9731: the track went
    # back and forth between the two ends, 25 % failed frames; masked, none). Not while lost: the
    # held position need not be the tip's, and the refound end is walked back instead (below)
    coil_end_min_length_px: float = 24.0  # a shorter coil's end lies where the tip may move in a frame
    refind_coil_end: bool = True  # a lost tip found again at a coil's end that lies farther from the
    # held position than the coil's other end is moved to that end (tracker/coil.py, other_end): with
    # the network's peak there, or without it when that end lies within the walk's tolerance of the
    # held position (the network may not see the tip yet: run 9943, 49 -> 5 % failed frames)
    distractors: DistractorPolicy | None = field(default_factory=DistractorPolicy)  # None: off.
    # The network's other strong peaks at init (the catheter's tip, ...) are followed through
    # the run and ignored by the searches made while the tip is lost (tracker/distractors.py)
    box_offset_max_px: float | None = None  # px; None: answer the network's peak. A number: the
    # reader's convention, where the confirmed box sits relative to the network's own peak on the
    # init frame (readers centre a box on the tip, or a few px proximal of it), is added to every
    # answer when it is within this many working px. Off: on 512 px synthetic runs, whose readers'
    # convention the network learnt, it made 30 of 48 runs slightly worse and 15 better
    box_offset_min_px: float = 1.0  # frame px; a smaller offset is the network's own scatter
    working_size: int | None = WORKING_SIZE  # 512 px; frames whose longer side exceeds it are shrunk to it
    # before tracking (a 1024 px run by half), since the network, the lengths above, the walk's
    # and the distractors' are all set for 512 px frames, where a tip is about 12 px. None:
    # track at native resolution
    refine_size: int | None = 64  # px; on a shrunk frame, the answer is refined in a crop this
    # large of the native frame (a template cut from the native init frame; None: not refined)
    # and moved to the peak there when it lies within refine_near_px and scores refine_min_score:
    # tracking holds at the working scale, precision comes from the native pixels
    refine_near_px: float = 6.0  # frame px
    refine_min_score: float = 0.5
    refine_mirror_average: bool = True  # with mirror_average on, the refinement's crop goes through the
    # mirror average too; off, through the network alone (a pass cheaper a frame). Off: on 50 fresh 1024 px
    # runs (169060-169109, declared beforehand) 140 -> 142 failed frames, mean 3.629 -> 3.637 px, 26 runs
    # better and 24 worse (the refinement moves only the answer, so the tracks are the same)


@dataclass
class FrameEstimate:
    frame: int
    forward: Box | None
    forward_confidence: float
    backward: Box | None
    backward_confidence: float
    disagreement_px: float
    box: Box
    confidence: float


@dataclass
class _Peak:
    center: tuple[float, float]
    score: float
    size: tuple[float, float]


class SiameseTracker(Tracker):
    name = "siamese"

    def __init__(self, weights: str | None = None, device: str = "cpu", num_threads: int | None = 1,
                 policy: SearchPolicy | None = None, backend: str = "auto") -> None:
        """``backend``: "onnxruntime" runs the search crops through onnxruntime (CPU only; about
        four times faster a crop than PyTorch's eager mode, the same maps to 1e-5), "torch" through
        PyTorch; "auto" takes onnxruntime on CPU for a network that exports, PyTorch otherwise."""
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
        self._inferences: dict[bool, object] = {}  # mirror_average -> what the crops run through
        self.config = loaded.config
        self.calibration = loaded.calibration
        self.weights_path = loaded.path
        self._version = f"siamese-{loaded.config.model.name}-{loaded.sha256[:12]}"
        self._sha256 = loaded.sha256
        self.policy = policy or SearchPolicy()
        if backend == "onnxruntime":
            self.inference.prepare(self.search_size)  # the export (about a second) before the first init
        self.stride = self.config.model.fuse_stride
        self._windows: dict[int, np.ndarray] = {}
        self._template_features: torch.Tensor | None = None
        self.lost = False
        self.frames_lost = 0
        self.last_score = 0.0
        self.scale = 1.0  # frame px per working px (set at init)
        self.box_offset = (0.0, 0.0)  # working px added to each answer (set at init)
        self._native_template: torch.Tensor | None = None  # for the refinement of shrunk frames
        self.refined = 0  # answers moved by the refinement in this run

    @property
    def inference(self):
        """What the crops run through under the current policy: the network, or the mean of it and
        its mirror image (``mirror_average``), in PyTorch or as its graph in onnxruntime."""
        return self._inference()

    def _inference(self, mirror: bool | None = None):
        """The inference with or without the mirror average (None: the policy's ``mirror_average``)."""
        mirror = bool(self.policy.mirror_average if mirror is None else mirror)
        if mirror not in self._inferences:
            network = MirrorAverage(self.network, self.mirror_offset_px) if mirror else self.network
            key = self._sha256 + (f":mirror{self.mirror_offset_px}" if mirror else "")  # one graph a network
            self._inferences[mirror] = (OnnxNetwork(network, key, self._threads)
                                        if self.backend == "onnxruntime" else network)
        return self._inferences[mirror]

    @property
    def mirror_offset_px(self) -> float:
        """The mirror average's offset stored with the confidence (``benchmarks.release --mirror-offset``;
        tracker/models/mirror.py), 0 when none is: the shipped weights carry none."""
        return float((self.calibration or {}).get("mirror_offset_px", 0.0))

    @property
    def search_size(self) -> int:
        return self.policy.search_size or self.config.model.search_size

    @property
    def model_version(self) -> str:
        return self._version

    # --- interface ----------------------------------------------------------------------
    @torch.inference_mode()
    def init(self, frame: np.ndarray, box: Box) -> None:
        frame = _check_frame(frame)
        self.scale = working_scale(frame.shape, self.policy.working_size)
        to_network = self.config.train.network_point  # the state keeps the network's convention (px it sees)
        working = box.scaled(1.0 / self.scale)
        self._init(shrink(frame, self.scale), Box.from_center(*to_network(*working.center), working.width,
                                                              working.height))
        self._native_template, self.refined = None, 0
        if self.scale != 1.0 and self.policy.refine_size:
            self._native_template = self._template(frame, to_network(*box.center), self._refine_mirror)

    @torch.inference_mode()
    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        if self._template_features is None:
            raise RuntimeError("init() must be called before update()")
        frame = _check_frame(frame)
        box, confidence = self._update(shrink(frame, self.scale))  # working px, the network's convention
        refined = (self._refine(frame, box.scaled(self.scale))
                   if self._native_template is not None and not self.lost else None)
        to_label, (dx, dy) = self.config.train.label_point, self.box_offset
        if refined is None:  # the convention holds in the px the network saw: the working frame's
            box = Box.from_center(*to_label(box.center[0] + dx, box.center[1] + dy), box.width,
                                  box.height).scaled(self.scale)
        else:  # a peak in the native frame
            box = Box.from_center(*to_label(refined.center[0] + dx * self.scale, refined.center[1] + dy * self.scale),
                                  refined.width, refined.height)
        return clip_center(box, frame.shape), confidence

    @property
    def label_offset_px(self) -> float:
        """How far up and left of the tip the network answers, in the px it sees: where the labels it
        learnt lay (``train.label_offset_px``; 0.5 for a file written before the synthetic labels moved to
        pixel corners at stop 37, 0 since). ``init`` takes it off the box it is given and ``update``
        adds it to its answer, so a tracker answers in pixel-corner coordinates with any weights."""
        return float(self.config.train.label_offset_px)

    @property
    def _refine_mirror(self) -> bool:
        return bool(self.policy.mirror_average and self.policy.refine_mirror_average)

    def _refine(self, frame: np.ndarray, box: Box) -> Box | None:
        """``box`` (frame px) moved to the network's peak in a ``refine_size`` crop of the
        native frame around it, matched with a template cut from the native init frame, when
        that peak is strong and near (None otherwise): the working frame holds half the pixels
        of a 1024 px one."""
        policy = self.policy
        peak = self._search(frame, box.center, policy.refine_size, policy.window_influence, self._native_template,
                            self._refine_mirror)
        near = math.hypot(peak.center[0] - box.center[0], peak.center[1] - box.center[1]) <= policy.refine_near_px
        if near and peak.score >= policy.refine_min_score:
            self.refined += 1
            return Box.from_center(*peak.center, box.width, box.height)
        return None

    def _init(self, frame: np.ndarray, box: Box) -> None:
        """``init`` on the working frame (``shrink``): the state (centres, distractors, the
        coil) is in working px, a frame coordinate divided by ``scale``."""
        self._template_features = self._template(frame, box.center)
        self.box_size = (box.width, box.height)
        self.center = box.center
        self.previous_center = box.center
        self.confident_center = box.center
        self.lost = False
        self.frames_lost = 0
        self.last_score = 1.0
        self._previous_frame = frame
        walk = self.policy.coil_walk
        self.coil: CoilShape | None = measure(CoilImage(frame), box.center, walk) if walk else None
        self.coil_moves = 0  # peaks moved to the coil's distal end in this run
        self.other_end_moves = 0  # refound tips moved to the coil's other end in this run
        self.coil_end_masked = 0  # searches in this run in which the coil's proximal end was ignored
        self.coil_end_offset: tuple[float, float] | None = None  # from the tip to the coil's proximal end
        self._masked_end: tuple[float, float] | None = None  # where it is ignored in this frame
        if self.coil is not None:
            self._measure_coil_end(frame, box.center)
        self.followed_surroundings = 0  # weak peaks astray not taken in this run
        self.rivals_scored = 0  # rivals searched again in this run (rival_score)
        self.rival_moves = 0  # ... and taken
        self.distractors: Distractors | None = None
        if self.policy.distractors is not None:
            self.distractors = Distractors(frame, self._look_alikes(frame, box.center), self.policy.distractors)
        self.box_offset = (0.0, 0.0)
        if self.policy.box_offset_max_px:
            peak = self._search(frame, box.center, self.search_size, self.policy.window_influence)
            offset = (box.center[0] - peak.center[0], box.center[1] - peak.center[1])
            distance = math.hypot(*offset)  # working px
            if self.policy.box_offset_min_px <= distance * self.scale and distance <= self.policy.box_offset_max_px:
                self.box_offset = offset  # the state keeps the network's convention
                self.center = self.previous_center = self.confident_center = peak.center

    def _update(self, frame: np.ndarray) -> tuple[Box, float]:
        policy = self.policy
        previous_frame, self._previous_frame = self._previous_frame, frame
        carried = bool(self.frames_lost and policy.context_size)
        if carried:  # lost before this frame: search where the surroundings carried the tip
            self._follow_context(previous_frame, frame)
        velocity = (self.center[0] - self.previous_center[0], self.center[1] - self.previous_center[1])
        gain = policy.velocity_gain if not self.frames_lost else 0.0
        predicted = (self.center[0] + gain * velocity[0], self.center[1] + gain * velocity[1])
        moved = None
        if policy.motion_context_size and not self.frames_lost:
            moved = self._surroundings_moved(previous_frame, frame, self.center, policy.motion_context_size)
            predicted = moved or predicted
        self._masked_end = None
        if self.coil_end_offset is not None and not self.frames_lost:
            self._masked_end = (predicted[0] + self.coil_end_offset[0], predicted[1] + self.coil_end_offset[1])
        if self.distractors is not None:
            self.distractors.carry(frame, self.confident_center)
        cells = self._cells(frame, predicted, self.search_size)
        peak = self._pick(cells, policy.window_influence)
        reach = policy.max_jump_px + policy.jump_growth_px * self.frames_lost
        if self._plausible(peak, predicted, reach):
            unmatched = moved is None and policy.motion_context_size and not self.frames_lost  # no match this frame
            anchor = predicted if unmatched and policy.weak_reach_without_match else moved
            if anchor is not None and self._astray(peak, anchor):
                return self._follow_surroundings(anchor, peak, frame)
            if policy.rival_score is not None and not self.frames_lost:
                peak = self._rival(cells, peak, frame)
            return self._accept(peak, frame)
        self.frames_lost += 1
        if policy.context_size and not carried:  # lost from this frame on
            self._follow_context(previous_frame, frame)
        if self.frames_lost >= policy.redetect_after:
            found = self._redetect(frame, policy.max_jump_px + policy.jump_growth_px * self.frames_lost)
            if found is not None and found.score >= policy.redetect_accept:
                return self._accept(found, frame)
        # Hold the last confident position (carried along with its surroundings if asked): a
        # hidden tip reappears near where it went.
        self.lost = True
        self.last_score = min(peak.score, policy.lost_score)
        box = Box.from_center(*self.confident_center, *self.box_size)
        return clip_center(box, frame.shape), self.calibrate(self.last_score)

    def _astray(self, peak: "_Peak", moved: tuple[float, float]) -> bool:
        """A weak peak away from where the surroundings moved: what the network finds beside a
        hidden tip."""
        weak = self.policy.weak_score is not None and peak.score < self.policy.weak_score
        return weak and math.hypot(peak.center[0] - moved[0], peak.center[1] - moved[1]) > self.policy.weak_reach_px

    def _rival(self, cells: dict[str, np.ndarray], peak: "_Peak", frame: np.ndarray) -> "_Peak":
        """The strongest other local maximum of the main search (``cells``) instead of ``peak`` when,
        each searched in a crop centred on it, the rival scores ``rival_score`` and beats ``peak`` by
        ``rival_margin``: the network's centre bias, not the tip, may be what holds the track."""
        policy = self.policy
        for _, x, y in sorted(_local_maxima(cells, policy.rival_min_score), key=lambda found: -found[0]):
            if math.hypot(x - peak.center[0], y - peak.center[1]) <= policy.rival_min_px:
                continue
            if self.distractors is not None and self.distractors.mask(np.array(x), np.array(y)):
                continue
            center = (x, y)
            break
        else:
            return peak
        self.rivals_scored += 1
        rival = self._search(frame, center, self.search_size, 0.0)
        if rival.score < policy.rival_score:
            return peak
        away = math.hypot(rival.center[0] - peak.center[0], rival.center[1] - peak.center[1]) > policy.rival_min_px
        if away and rival.score >= self._search(frame, peak.center, self.search_size, 0.0).score + policy.rival_margin:
            self.rival_moves += 1
            return rival
        return peak

    def _follow_surroundings(self, moved: tuple[float, float], peak: "_Peak", frame: np.ndarray) -> tuple[Box, float]:
        """Answer where the surroundings moved instead of a weak peak astray; still tracked."""
        self.followed_surroundings += 1
        return self._answer(moved, peak.score, frame)

    def _follow_context(self, previous_frame: np.ndarray, frame: np.ndarray) -> None:
        """Move the held position as its surroundings moved since the previous frame."""
        moved = self._surroundings_moved(previous_frame, frame, self.confident_center, self.policy.context_size)
        if moved is not None:
            self.confident_center = moved
        self.center = self.previous_center = self.confident_center

    def _surroundings_moved(self, previous_frame: np.ndarray, frame: np.ndarray, center: tuple[float, float],
                            side: int) -> tuple[float, float] | None:
        """Where the ``side`` px around ``center`` in ``previous_frame`` lie in ``frame``, found
        within ``context_reach`` by normalised cross-correlation; None for a flat patch or a weak match."""
        surroundings = TemplateMatcher(previous_frame, Box.from_center(*center, float(side), float(side)), context=0)
        if float(surroundings.template.std()) < 2.0:  # a flat patch matches anything
            return None
        match = surroundings.match(frame, center, radius=self.policy.context_reach)
        return match.center if match.score >= self.policy.context_min_score else None

    def _plausible(self, peak: "_Peak", predicted: tuple[float, float], reach: float) -> bool:
        """A peak strong enough, and near enough to the prediction unless it is very strong.
        Taking the target back after a loss needs ``redetect_accept``, not just ``lost_score``:
        while the tip is hidden, weak look-alikes must not capture the track."""
        policy = self.policy
        if self.frames_lost:
            floor, strong = policy.redetect_accept, policy.lost_jump_score
        else:
            floor, strong = policy.lost_score, policy.confident_jump_score
        if peak.score < floor:
            return False
        jump = math.hypot(peak.center[0] - predicted[0], peak.center[1] - predicted[1])
        return jump <= reach or peak.score >= strong

    def _accept(self, peak: "_Peak", frame: np.ndarray) -> tuple[Box, float]:
        if self.frames_lost and self.policy.refind_coil_end:
            peak = self._from_coil_end(peak, frame)
        peak = self._to_coil_end(peak, frame)
        self.lost = False
        self.frames_lost = 0
        return self._answer(peak.center, peak.score, frame)

    def _answer(self, center: tuple[float, float], score: float, frame: np.ndarray) -> tuple[Box, float]:
        """The tracked position moves to ``center``; its box and the confidence of ``score``."""
        self.previous_center, self.center = self.center, center
        self.confident_center = center
        self.last_score = score
        box = Box.from_center(center[0], center[1], *self.box_size)
        return clip_center(box, frame.shape), self.calibrate(score)

    def _to_coil_end(self, peak: "_Peak", frame: np.ndarray) -> "_Peak":
        """The network's peak at the coil's distal end instead of ``peak`` when ``peak`` lies
        on the coil's proximal end or along the coil (and the network agrees there is a tip
        there); the coil's direction then follows the accepted tip."""
        walk = self.policy.coil_walk
        if walk is None or self.coil is None or not self.coil.usable:
            return peak
        image = CoilImage(frame, around=peak.center)
        end = distal_end(image, peak.center, self.coil, walk)
        if end is not None:
            there = self._search(frame, end, self.search_size, self.policy.window_influence)
            near = math.hypot(there.center[0] - end[0], there.center[1] - end[1]) <= self.policy.coil_near_px
            if near and there.score >= max(self.policy.coil_accept_score, self.policy.coil_accept_share * peak.score):
                peak = there
                self.coil_moves += 1
        self.coil = follow(image, peak.center, self.coil, walk)
        self._measure_coil_end(frame, peak.center)
        return peak

    def _from_coil_end(self, peak: "_Peak", frame: np.ndarray) -> "_Peak":
        """A lost tip found again at a coil's end: the coil's other end instead, when that end lies
        nearer the held position (tracker/coil.py, ``other_end``), with the network's peak there, or
        without it when the held position is within the walk's tolerance of that end. The coil's
        direction is then the refound one (the followed direction went stale while the tip was lost)."""
        walk, coil = self.policy.coil_walk, self.coil
        if walk is None or coil is None or not coil.usable:
            return peak
        held = self.confident_center
        end = other_end(CoilImage(frame, around=peak.center), peak.center, held, coil, walk)
        if end is None:
            return peak
        tolerance = length_tolerance(coil, walk)
        there = self._search(frame, end, self.search_size, self.policy.window_influence)
        if (math.hypot(there.center[0] - end[0], there.center[1] - end[1]) <= tolerance
                and there.score >= max(self.policy.coil_accept_score, self.policy.coil_accept_share * peak.score)):
            found = there
        elif math.hypot(end[0] - held[0], end[1] - held[1]) <= tolerance:
            found = _Peak(end, peak.score, peak.size)
        else:
            return peak
        along = (peak.center[0] - found.center[0], peak.center[1] - found.center[1])
        norm = math.hypot(*along) or 1.0
        self.coil = replace(coil, direction=(along[0] / norm, along[1] / norm))
        self.other_end_moves += 1
        return found

    def _measure_coil_end(self, frame: np.ndarray, tip: tuple[float, float]) -> None:
        """Where the coil's proximal end lies from ``tip`` (kept from the last frame whose walk
        found it; none for a short or unusable coil, or with the mask off). The frame is smoothed
        around the coil's middle only, far enough to hold the walk: the whole frame's blur would
        cost more than the walk."""
        policy, coil = self.policy, self.coil
        if (not policy.coil_end_mask_px or policy.coil_walk is None or coil is None or not coil.usable
                or coil.length_px < policy.coil_end_min_length_px):
            self.coil_end_offset = None
            return
        half = 0.5 * coil.length_px
        middle = (tip[0] + half * coil.direction[0], tip[1] + half * coil.direction[1])
        image = CoilImage(frame, around=middle, window_px=int(coil.length_px) + 16)
        end = proximal_end(image, tip, coil, policy.coil_walk)
        if end is not None:
            self.coil_end_offset = (end[0] - tip[0], end[1] - tip[1])

    # --- pieces -------------------------------------------------------------------------
    def calibrate(self, score: float) -> float:
        """P(centre error <= 2 px) given the raw peak score (Platt scaling on its logit)."""
        if not self.calibration or "a" not in self.calibration:
            return float(min(max(score, 0.0), 1.0))
        logit = math.log(max(score, 1e-6) / max(1.0 - score, 1e-6))
        z = self.calibration["a"] * logit + self.calibration["b"]
        return float(1.0 / (1.0 + math.exp(-max(min(z, 50.0), -50.0))))

    def _template(self, frame: np.ndarray, center: tuple[float, float], mirror: bool | None = None) -> torch.Tensor:
        """The network's template features of the ``template_size`` crop around ``center``, for the
        policy's inference or, given ``mirror``, for that one."""
        size = self.config.model.template_size
        return self._inference(mirror).template(self._tensor(warp_crop(frame, crop_transform(center, size), size)))

    def _tensor(self, crop: np.ndarray) -> torch.Tensor:
        return normalise_crop(torch.from_numpy(crop).to(self.device)[None, None])

    def _window(self, grid: int) -> np.ndarray:
        if grid not in self._windows:
            hann = np.hanning(grid + 1)[:grid]  # peak at index grid/2: the crop centre's cell
            self._windows[grid] = np.outer(hann, hann).astype(np.float32)
        return self._windows[grid]

    def _cells(self, frame: np.ndarray, center: tuple[float, float], size: int,
               template: torch.Tensor | None = None, mirror: bool | None = None) -> dict[str, np.ndarray]:
        """The network's maps over a ``size`` crop around ``center``; "cx" and "cy" in frame
        coordinates. ``mirror`` (None: the policy's ``mirror_average``) picks the inference, and
        ``template`` must come from the same one."""
        height, width = frame.shape
        center = (min(max(center[0], 0.0), float(width)), min(max(center[1], 0.0), float(height)))
        crop_center = (float(round(center[0])), float(round(center[1])))
        matrix = crop_transform(crop_center, size)
        crop = warp_crop(frame, matrix, size)
        template = self._template_features if template is None else template
        outputs = self._inference(mirror).track(template, self._tensor(crop))
        cells = {key: value[0].float().cpu().numpy() for key, value in decode(outputs, self.stride).items()}
        cells["cx"] = cells["cx"] - matrix[0, 2]
        cells["cy"] = cells["cy"] - matrix[1, 2]
        return cells

    def _search(self, frame: np.ndarray, center: tuple[float, float], size: int, window_influence: float,
                template: torch.Tensor | None = None, mirror: bool | None = None) -> _Peak:
        return self._pick(self._cells(frame, center, size, template, mirror), window_influence, template)

    def _pick(self, cells: dict[str, np.ndarray], window_influence: float,
              template: torch.Tensor | None = None) -> _Peak:
        """The peak of ``cells`` under the motion window (``window_influence``), with what the
        state hides (known distractors while lost, the coil's proximal end while tracked) masked."""
        score = cells["score"]
        if self.frames_lost and self.distractors is not None and len(self.distractors):  # searching for a lost tip
            score = np.where(self.distractors.mask(cells["cx"], cells["cy"]), 0.0, score).astype(np.float32)
        elif not self.frames_lost and self._masked_end is not None and template is None:  # a tracked tip
            end_x, end_y = self._masked_end
            hidden = np.hypot(cells["cx"] - end_x, cells["cy"] - end_y) < self.policy.coil_end_mask_px
            if hidden.any():
                self.coil_end_masked += 1
                score = np.where(hidden, 0.0, score).astype(np.float32)
        grid = score.shape[0]
        penalised = score * (1.0 - window_influence) + self._window(grid) * window_influence
        row, col = np.unravel_index(int(np.argmax(penalised)), penalised.shape)
        k = self.policy.neighbourhood
        rows = slice(max(row - k, 0), min(row + k + 1, grid))
        cols = slice(max(col - k, 0), min(col + k + 1, grid))
        weights = score[rows, cols]
        weights = weights / max(float(weights.sum()), 1e-12)
        cx = float((cells["cx"][rows, cols] * weights).sum())
        cy = float((cells["cy"][rows, cols] * weights).sum())
        size_estimate = (float((cells["w"][rows, cols] * weights).sum()), float((cells["h"][rows, cols] * weights).sum()))
        return _Peak((cx, cy), float(score[row, col]), size_estimate)

    def _tile_centers(self, center: tuple[float, float], per_side: int = 3) -> list[tuple[float, float]]:
        """A ``per_side`` x ``per_side`` scan of search-size crops around ``center``, spaced so
        that 3 x 3 span ``redetect_size`` (5 x 5 reach 80 px further each way)."""
        spacing = max(1.0, (self.policy.redetect_size - self.search_size) / 2)
        offsets = [k * spacing for k in range(-(per_side // 2), per_side // 2 + 1)]
        return [(center[0] + dx, center[1] + dy) for dy in offsets for dx in offsets]

    def _look_alikes(self, frame: np.ndarray, tip: tuple[float, float]) -> list[tuple[float, float]]:
        """The network's local maxima over the scan at init (``scan_tiles``: the re-detection
        region by default, or wider) that score like a tip but lie away from the confirmed
        ``tip``, strongest first, one per look-alike."""
        policy = self.policy.distractors
        found = []
        for center in self._tile_centers(tip, policy.scan_tiles):
            found += _local_maxima(self._cells(frame, center, self.search_size), policy.min_score)
        kept: list[tuple[float, float]] = []
        for _, x, y in sorted(found, reverse=True):
            if math.hypot(x - tip[0], y - tip[1]) <= policy.min_separation_px:
                continue
            if all(math.hypot(x - kx, y - ky) > policy.mask_px for kx, ky in kept):  # the same one, seen twice
                kept.append((x, y))
        return kept

    def _redetect(self, frame: np.ndarray, reach: float) -> _Peak | None:
        """The best plausible peak (within ``reach`` of the last confident position, or very
        strong) over a wider region around that position."""
        if self.policy.redetect_mode == "wide":
            candidates = [self._search(frame, self.confident_center, self.policy.redetect_size,
                                       self.policy.window_influence * 0.5)]
        else:
            candidates = [self._search(frame, center, self.search_size, 0.0)
                          for center in self._tile_centers(self.confident_center)]
        plausible = [p for p in candidates if self._plausible(p, self.confident_center, reach)]
        return max(plausible, key=lambda p: p.score) if plausible else None

    # --- consistency between confirmed frames ---------------------------------------------
    def track_range(self, frames, start: int, box: Box, stop: int) -> list[tuple[int, Box, float]]:
        """Track from ``start`` (given ``box``) frame by frame to ``stop`` (either direction)."""
        step = 1 if stop >= start else -1
        self.init(frames[start], box)
        return [(index, *self.update(frames[index])) for index in range(start + step, stop + step, step)]

    def forward_backward(self, frames, start: int, box_start: Box, end: int, box_end: Box) -> list[FrameEstimate]:
        """Both directions between two confirmed frames; the blend weighs each direction by
        its confidence and by its closeness to its own start (drift grows with distance)."""
        if end <= start:
            raise ValueError(f"end ({end}) must come after start ({start})")
        forward = {i: (b, c) for i, b, c in self.track_range(frames, start, box_start, end)}
        backward = {i: (b, c) for i, b, c in self.track_range(frames, end, box_end, start)}
        forward[start], backward[end] = (box_start, 1.0), (box_end, 1.0)
        estimates = []
        span = end - start
        for index in range(start, end + 1):
            (fb, fc), (bb, bc) = forward[index], backward[index]
            position = (index - start) / span
            wf = max(fc, 1e-3) * (1.0 - position + 1e-3)
            wb = max(bc, 1e-3) * (position + 1e-3)
            share = wf / (wf + wb)
            blended = Box(*(share * a + (1 - share) * b for a, b in zip(fb.as_list(), bb.as_list())))
            confidence = share * fc + (1 - share) * bc
            if index in (start, end):  # the confirmed frames keep their confirmed boxes
                blended, confidence = (box_start, 1.0) if index == start else (box_end, 1.0)
            estimates.append(FrameEstimate(index, fb, fc, bb, bc, fb.center_distance(bb), blended, confidence))
        return estimates


def _local_maxima(cells: dict[str, np.ndarray], min_score: float) -> list[tuple[float, float, float]]:
    """(score, x, y) of each cell of ``cells`` that scores at least ``min_score`` and no less than its
    eight neighbours, in row-major order."""
    score = cells["score"]
    peaks = (score >= cv2.dilate(score, np.ones((3, 3), np.uint8))) & (score >= min_score)
    return [(float(score[row, col]), float(cells["cx"][row, col]), float(cells["cy"][row, col]))
            for row, col in zip(*np.nonzero(peaks))]


def _check_frame(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"expected a 2-D grey frame, got shape {frame.shape}")
    if frame.dtype != np.uint8:
        raise ValueError(f"expected a uint8 frame, got {frame.dtype}")
    return frame
