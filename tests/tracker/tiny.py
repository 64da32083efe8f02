"""Tiny configurations and data shared by the tracker tests (fast on two CPU cores)."""

from __future__ import annotations

import numpy as np

from annotations.boxes import Box
from tracker.models.config import Config, ModelConfig
from tracker.training.data import TrackingSequence


def tiny_model_config(**overrides) -> ModelConfig:
    values = dict(backbone_width=8, neck_channels=16, head_channels=16, head_layers=1, transformer_heads=2,
                  transformer_ffn=32, dean_kernels=4, template_size=32, search_size=64)
    values.update(overrides)
    return ModelConfig(**values)


def tiny_config(**train_overrides) -> Config:
    config = Config(model=tiny_model_config())
    config.merge({"train.epochs": 2, "train.samples_per_epoch": 32, "train.batch_size": 8,
                  "train.validation_pairs": 16, "train.warmup_steps": 2, "train.search_shift_sigma": 6.0,
                  "train.search_shift_max": 12.0, "train.lr": 0.01,
                  "train.search_size": 0})
    config.merge(train_overrides)
    return config


def toy_sequence(seed: int, frames: int = 12, size: int = 96, name: str | None = None) -> TrackingSequence:
    """A dark blob with a tail (a wire's tip) moving smoothly over a noisy grey background."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) + 0.5
    start = rng.uniform(size * 0.3, size * 0.7, 2)
    velocity = rng.uniform(-2.0, 2.0, 2)
    images, boxes = [], []
    for index in range(frames):
        cx, cy = start + velocity * index
        image = 150 + rng.normal(0, 4, (size, size))
        image -= 90 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 2.0 ** 2))
        tail = (np.abs(yy - cy) < 1.2) & (xx < cx) & (xx > cx - 20)
        image[tail] -= 50
        images.append(np.clip(image, 0, 255).astype(np.uint8))
        boxes.append(Box.from_center(float(cx), float(cy), 12.0))
    return TrackingSequence(name or f"toy_{seed}", np.stack(images), tuple(boxes))
