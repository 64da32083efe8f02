"""Configuration of the Siamese tracker: model, crops and training, with defaults.

Merging a user's values is strict (OSTrack's ``update_config`` style): a key that is
not a field raises, so a typo in ``--config model.neck_chanels=48`` is an error and not
a silently ignored setting. Values given as text are converted to the field's type.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping


@dataclass
class ModelConfig:
    name: str = "light"  # goes into model_version; the profile and card refer to it
    backbone: str = "light"  # "light", "resnet18", "resnet50"
    backbone_width: int = 16  # base width of the light backbone (channels at stride 2)
    neck_channels: int = 32  # channels after the adjustment layers (all four levels)
    fuse_stride: int = 4  # the levels are fused at this stride: the response map's stride
    dean_kernels: int = 8  # directional kernels, Sobel at 0, 22.5, 45, ... degrees
    transformer_layers: int = 1
    transformer_heads: int = 4
    transformer_stride: int = 8  # tokens are taken at this stride (pooled from the fused map)
    transformer_ffn: int = 64
    correlation: str = "dft"  # "dft" (matmul with DFT matrices, exports to ONNX) or "fft" (torch.fft)
    correlation_eps: float = 0.1  # regulariser, relative to the template's mean spectral power
    head_channels: int = 32
    head_layers: int = 2
    template_size: int = 32  # px, native resolution
    search_size: int = 128  # px, native resolution: +-48 px around the last position is covered
    group_norm_groups: int = 32  # GroupNorm groups where the channel count allows, else fewer
    input_norm: str = "fixed"  # "fixed" or "crop": how crops are normalised (siamese.normalise_crop)


@dataclass
class TrainConfig:
    epochs: int = 20
    samples_per_epoch: int = 2048
    batch_size: int = 32
    lr: float = 0.02
    momentum: float = 0.9
    weight_decay: float = 1e-4
    warmup_steps: int = 50
    max_gap: int = 30  # frames between template and search frame
    negative_fraction: float = 0.1
    search_size: int = 96  # px, search crops in training (0: the model's); the network is
    # convolutional, and smaller crops train faster per sample than the runtime's 128 px
    search_shift_sigma: float = 12.0  # px: how far from the crop centre the target is put (motion)
    search_shift_max: float = 30.0
    positive_radius: float = 2.0  # cells of the response map whose centre is within this many cells
    lambda_giou: float = 1.0  # lambda_1
    lambda_bce: float = 1.0  # lambda_2 (classification and centerness)
    lambda_l1: float = 1.0  # lambda_3 (Smooth-L1 on centre offset and log size)
    distractor_fraction: float = 0.3  # share of positive pairs whose search crop is centred on a
    # look-alike instead of the target: a peak of the template's normalised cross-correlation
    # over the search frame away from the tip (the coil's other end, the catheter tip, a vessel
    # ending). Random crops rarely hold them, yet they are what captures a track at run time
    distractor_peaks: int = 4  # look-alikes considered per frame (the strongest, one per region)
    distractor_min_px: float = 12.0  # a look-alike is at least this far from the tip
    rotation_deg: float = 30.0  # template and search turned together (the projection)
    relative_rotation_deg: float = 8.0  # the search turned further, up to this: the tip turning
    # between the template's frame and the search frame (a wire advancing round a bend, a torque)
    scale_range: float = 0.1
    intensity_range: float = 0.4  # log-gain and offset (x 128 grey levels) of a pair's display chain
    gamma_range: float = 0.6  # gamma between 1 / (1 + r) and 1 + r
    saturation_fraction: float = 0.3  # pairs whose darkest and brightest grey levels are clipped
    few_levels_fraction: float = 0.2  # pairs left with 16-64 grey levels (a wide window on 12-16 bit data)
    jpeg_fraction: float = 0.3  # pairs whose crops went through JPEG (quality 30-95)
    noise_sigma: float = 10.0  # grey levels, upper bound of the per-crop Gaussian noise
    blur_sigma: float = 1.5  # upper bound of the per-crop Gaussian blur
    synthetic_cases: int = 128  # runs of the synthetic generator, when training on it
    synthetic_frames: int = 60
    synthetic_size: int = 512
    validation_fraction: float = 0.125
    validation_pairs: int = 256
    seed: int = 0
    num_threads: int = 1  # on shared cores, one thread per process avoids OpenMP stalls
    grad_clip: float = 5.0


@dataclass
class Config:
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Config":
        """The config a weights file or checkpoint holds. Its training section may name options an
        earlier release had and this one has not: they are dropped (the network does not depend on
        them); an unknown model key is an error."""
        config = cls()
        known_train = {f.name for f in dataclasses.fields(TrainConfig)}
        for section, entries in values.items():
            if section not in ("model", "train") or not isinstance(entries, Mapping):
                raise KeyError(f"unknown config section {section!r} (expected 'model' or 'train')")
            config.merge({f"{section}.{key}": value for key, value in entries.items()
                          if section == "model" or key in known_train})
        return config

    def merge(self, values: Mapping[str, Any]) -> "Config":
        """Set ``section.key`` (or a bare ``key`` that exists in one section) in place."""
        for dotted, value in values.items():
            section_name, key = _resolve(dotted)
            section = getattr(self, section_name)
            current = getattr(section, key)
            setattr(section, key, convert_value(value, type(current), dotted))
        return self


def _resolve(dotted: str) -> tuple[str, str]:
    names = {"model": {f.name for f in dataclasses.fields(ModelConfig)},
             "train": {f.name for f in dataclasses.fields(TrainConfig)}}
    if "." in dotted:
        section, key = dotted.split(".", 1)
        if section not in names:
            raise KeyError(f"unknown config section {section!r} in {dotted!r} (expected 'model' or 'train')")
        if key not in names[section]:
            raise KeyError(f"unknown config key {dotted!r}")
        return section, key
    owners = [section for section, keys in names.items() if dotted in keys]
    if len(owners) != 1:
        raise KeyError(f"unknown config key {dotted!r}" if not owners else f"ambiguous config key {dotted!r}")
    return owners[0], dotted


def convert_value(value: Any, kind: type, key: str) -> Any:
    """``value`` (a command-line string, or a value of its own) as ``kind``; ``key`` names it in the error."""
    if not isinstance(value, str) or kind is str:
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if not isinstance(value, kind):
            raise ValueError(f"config {key!r} expects {kind.__name__}, got {value!r}")
        return value
    try:
        if kind is bool:
            if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError(value)
            return value.lower() in ("true", "1", "yes")
        return kind(value)
    except ValueError:
        raise ValueError(f"config {key!r} expects {kind.__name__}, got {value!r}") from None


def parse_overrides(items: list[str] | None) -> dict[str, str]:
    """``KEY=VALUE`` strings from the command line."""
    overrides: dict[str, str] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"expected KEY=VALUE, got {item!r}")
        overrides[key.strip()] = value.strip()
    return overrides
