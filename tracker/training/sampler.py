"""Template/search pair sampling within a sequence (with a frame gap) and negative pairs.

Every pair is a pure function of (seed, epoch, index): any process of a distributed run,
and a resumed run, draws exactly the same pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset

from annotations.boxes import Box
from tracker.models.config import ModelConfig, TrainConfig
from tracker.training.augment import Geometry, photometric_pair, sample_geometry
from tracker.training.data import TrackingSequence
from tracker.training.processing import apply_transform, assign_labels, crop_transform, warp_crop


@dataclass(frozen=True)
class Pair:
    template_frame: np.ndarray
    template_box: Box
    search_frame: np.ndarray
    search_box: Box | None  # None: a negative pair, the target is not in the search frame
    search_center: tuple[float, float] | None = None  # crop here (a look-alike) instead of near the target


class PairSampler:
    def __init__(self, sequences: list[TrackingSequence], config: TrainConfig) -> None:
        self.sequences = [s for s in sequences if len(s.labelled()) >= 2]
        if not self.sequences:
            raise ValueError("no sequence with at least two labelled frames to train on")
        self.config = config
        weights = np.array([len(s.labelled()) for s in self.sequences], np.float64)
        self.weights = weights / weights.sum()

    def sample(self, rng: np.random.Generator) -> Pair:
        sequence = self.sequences[rng.choice(len(self.sequences), p=self.weights)]
        labelled = sequence.labelled()
        template_index = labelled[rng.integers(len(labelled))]
        near = [i for i in labelled if 0 < abs(i - template_index) <= self.config.max_gap]
        search_index = near[rng.integers(len(near))] if near else template_index
        template = (sequence.frames[template_index], sequence.boxes[template_index])
        if rng.random() < self.config.negative_fraction:
            return self._negative(rng, sequence, template)
        search = (sequence.frames[search_index], sequence.boxes[search_index])
        if rng.random() < self.config.distractor_fraction:
            peaks = look_alikes(template[0], template[1], search[0], search[1].center,
                                self.config.distractor_peaks, self.config.distractor_min_px)
            if peaks:
                return Pair(*template, *search, search_center=peaks[rng.integers(len(peaks))])
        return Pair(*template, *search)

    def _negative(self, rng: np.random.Generator, sequence: TrackingSequence, template) -> Pair:
        """Search in another sequence (or, with one sequence only, a frame far from the tip)."""
        others = [s for s in self.sequences if s is not sequence]
        source = others[rng.integers(len(others))] if others else sequence
        frame_index = rng.integers(len(source))
        return Pair(template[0], template[1], source.frames[frame_index], None)


def search_shift(rng: np.random.Generator, config: TrainConfig) -> np.ndarray:
    """How far (x, y) from the tip a search crop is centred, as the tracker's crop is from it."""
    return np.clip(rng.normal(0.0, config.search_shift_sigma, 2), -config.search_shift_max, config.search_shift_max)


def look_alikes(template_frame: np.ndarray, template_box: Box, frame: np.ndarray, target: tuple[float, float],
                count: int, min_distance: float) -> list[tuple[float, float]]:
    """Where ``frame`` looks most like the tip but is not it: the strongest peaks of the
    normalised cross-correlation of the template's tip patch over the frame, at least
    ``min_distance`` px from ``target`` and from each other."""
    import cv2

    side = int(max(16, round(2 * max(template_box.width, template_box.height))))
    patch = warp_crop(template_frame, crop_transform(template_box.center, side), side)
    if frame.shape[0] <= side or frame.shape[1] <= side:
        return []
    response = cv2.matchTemplate(frame.astype(np.float32), patch, cv2.TM_CCOEFF_NORMED)
    half = side / 2.0
    ys, xs = np.mgrid[0:response.shape[0], 0:response.shape[1]]
    xs, ys = xs + half, ys + half  # response cell -> frame position of the patch centre
    response[(xs - target[0]) ** 2 + (ys - target[1]) ** 2 < min_distance ** 2] = -1.0
    peaks = []
    for _ in range(count):
        row, col = np.unravel_index(int(np.argmax(response)), response.shape)
        if response[row, col] <= 0.0:
            break
        x, y = float(xs[row, col]), float(ys[row, col])
        peaks.append((x, y))
        response[(xs - x) ** 2 + (ys - y) ** 2 < min_distance ** 2] = -1.0
    return peaks


class PairDataset(Dataset):
    """Processed, augmented pairs as tensors; ``augment=False`` for validation."""

    def __init__(self, sequences: list[TrackingSequence], train: TrainConfig, model: ModelConfig, length: int,
                 seed: int, augment: bool = True) -> None:
        self.sampler = PairSampler(sequences, train)
        self.train = train
        self.model = model
        self.length = length
        self.seed = seed
        self.augment = augment
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        epoch = self.epoch if self.augment else 0
        rng = np.random.default_rng([self.seed, epoch, index, 1 if self.augment else 2])
        return make_sample(self.sampler.sample(rng), rng, self.train, self.model, self.augment)


def make_sample(pair: Pair, rng: np.random.Generator, train: TrainConfig, model: ModelConfig,
                augment: bool) -> dict[str, torch.Tensor]:
    template_geometry, search_geometry = sample_geometry(rng, train) if augment else (Geometry(), Geometry())
    template_matrix = crop_transform(pair.template_box.center, model.template_size,
                                     template_geometry.angle_deg, template_geometry.scale)
    template = warp_crop(pair.template_frame, template_matrix, model.template_size)

    height, width = pair.search_frame.shape
    search_size = train.search_size or model.search_size
    search_box = pair.search_box
    if pair.search_center is not None:
        # A look-alike near the crop centre, as a track that strayed would see it; the tip stays
        # labelled when it lies in the crop too.
        shift = np.clip(rng.normal(0.0, 4.0, 2), -8.0, 8.0)
        center = (float(round(pair.search_center[0] + shift[0])), float(round(pair.search_center[1] + shift[1])))
    elif pair.search_box is not None:
        shift = search_shift(rng, train)
        cx, cy = pair.search_box.center
        center = (cx + shift[0], cy + shift[1])
        if search_geometry == Geometry():
            center = (float(round(center[0])), float(round(center[1])))  # pixel-aligned, as at run time
    else:
        # Anywhere away from the template's position (the template box is from another
        # frame or sequence, but keep the crop off the tip if it is the same sequence).
        center = (rng.uniform(0, width), rng.uniform(0, height))
    search_matrix = crop_transform(center, search_size, search_geometry.angle_deg, search_geometry.scale)
    search = warp_crop(pair.search_frame, search_matrix, search_size)
    if pair.search_center is not None and search_box is not None:
        x, y = apply_transform(search_matrix, *search_box.center)
        margin = max(search_box.width, search_box.height) / 2
        if not (margin <= x <= search_size - margin and margin <= y <= search_size - margin):
            search_box = None  # the tip is outside this crop: a pair without the target
    if augment:
        template, search = photometric_pair(template, search, rng, train)

    grid = search_size // model.fuse_stride
    target_center = None
    target_size = (0.0, 0.0)
    box = np.zeros(4, np.float32)
    if search_box is not None:
        target_center = apply_transform(search_matrix, *search_box.center)
        scale = search_geometry.scale
        target_size = (search_box.width * scale, search_box.height * scale)
        box = np.array([target_center[0] - target_size[0] / 2, target_center[1] - target_size[1] / 2,
                        target_center[0] + target_size[0] / 2, target_center[1] + target_size[1] / 2], np.float32)
    labels = assign_labels(target_center, target_size, grid, model.fuse_stride, train.positive_radius)
    return {
        "template": torch.from_numpy(np.ascontiguousarray(template))[None],
        "search": torch.from_numpy(np.ascontiguousarray(search))[None],
        "cls": torch.from_numpy(labels["cls"]),
        "ctr": torch.from_numpy(labels["ctr"]),
        "offset": torch.from_numpy(labels["offset"]),
        "size": torch.from_numpy(labels["size"]),
        "box": torch.from_numpy(box),
        "has_target": torch.tensor(float(search_box is not None)),
    }
