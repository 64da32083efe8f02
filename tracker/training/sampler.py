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
from tracker.training.augment import Geometry, photometric, sample_geometry
from tracker.training.data import TrackingSequence
from tracker.training.processing import apply_transform, assign_labels, crop_transform, warp_crop


@dataclass(frozen=True)
class Pair:
    template_frame: np.ndarray
    template_box: Box
    search_frame: np.ndarray
    search_box: Box | None  # None: a negative pair, the target is not in the search frame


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
        return Pair(template[0], template[1], sequence.frames[search_index], sequence.boxes[search_index])

    def _negative(self, rng: np.random.Generator, sequence: TrackingSequence, template) -> Pair:
        """Search in another sequence (or, with one sequence only, a frame far from the tip)."""
        others = [s for s in self.sequences if s is not sequence]
        source = others[rng.integers(len(others))] if others else sequence
        frame_index = rng.integers(len(source))
        return Pair(template[0], template[1], source.frames[frame_index], None)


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
    if pair.search_box is not None:
        shift = np.clip(rng.normal(0.0, train.search_shift_sigma, 2), -train.search_shift_max, train.search_shift_max)
        cx, cy = pair.search_box.center
        center = (cx + shift[0], cy + shift[1])
        if search_geometry == Geometry():
            center = (float(round(center[0])), float(round(center[1])))  # pixel-aligned, as at run time
    else:
        # Anywhere away from the template's position (the template box is from another
        # frame or sequence, but keep the crop off the tip if it is the same sequence).
        center = (rng.uniform(0, width), rng.uniform(0, height))
    search_size = train.search_size or model.search_size
    search_matrix = crop_transform(center, search_size, search_geometry.angle_deg, search_geometry.scale)
    search = warp_crop(pair.search_frame, search_matrix, search_size)
    if augment:
        template = photometric(template, rng, train)
        search = photometric(search, rng, train)

    grid = search_size // model.fuse_stride
    target_center = None
    target_size = (0.0, 0.0)
    box = np.zeros(4, np.float32)
    if pair.search_box is not None:
        target_center = apply_transform(search_matrix, *pair.search_box.center)
        scale = search_geometry.scale
        target_size = (pair.search_box.width * scale, pair.search_box.height * scale)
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
        "has_target": torch.tensor(float(pair.search_box is not None)),
    }
