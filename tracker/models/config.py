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
    hidden_fraction: float = 0.0  # share of pairs whose search crop lies where the tip is hidden
    # (synthetic runs know where: under a contrast-filled vessel, outside the field), labelled
    # "no target": a covered tip must not hand its score to the look-alikes around it. At 0.15,
    # over three training seeds on seeds 9700-9747, it moved the failure rates from 3.8 / 7.2 / 10.3 %
    # to 4.3 / 6.8 / 13.4 % (tracker/weights/HISTORY.md), so it is off
    covered_fraction: float = 0.0  # share of pairs whose search frame is one where the tip lies under
    # a band at least ``covered_min`` as dense as the coil (a filled vessel, the catheter; synthetic
    # runs know it): where tracks begin to fail on fresh runs (on the 100 worst runs of 100000-100999,
    # 57 % of the failure stretches began under a band of 0.5 or more, or in hidden frames just
    # before; 23 % of the visible frames lie under one). At 0.3, training seeds 2, 3, 5 and 6 failed
    # 266 / 454 / 475 / 468 -> 296 / 427 / 524 / 363 frames of 240 seen runs, and fine-tuning the
    # shipped network with it 266 -> 437 (tracker/weights/HISTORY.md), so it is off
    covered_min: float = 0.5
    search_size: int = 96  # px, search crops in training (0: the model's); the network is
    # convolutional, and smaller crops train faster per sample than the runtime's 128 px
    search_shift_sigma: float = 12.0  # px: how far from the crop centre the target is put (motion).
    # 18 (max 40) in the four fine-tunes, against a centre bias of the network's score: on 1000 fresh
    # runs (161000-161999, declared beforehand) 1909 -> 2234 failed frames, 47 runs better, 58 worse,
    # and the bias stayed (tracker/weights/HISTORY.md)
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
    known_look_alike_share: float = 0.0  # of those pairs, the share centred on a look-alike the data
    # names (synthetic runs: the coil's proximal end, the catheter tip) instead of a correlation peak
    look_alike_target_fraction: float = 0.0  # share of pairs whose template and target are a named
    # look-alike (synthetic runs: the coil's proximal end, the catheter tip) instead of the tip, which
    # is then a negative: the network must match the template, not answer "a tip" wherever one lies
    # (trained without them, the twin's template scores the tip higher than the twin). At 0.25, on
    # training seeds 0-2 over six sets (189 runs), failures fell by 1.6 and 3.7 points for seeds 1
    # and 2 and rose by 0.2 for seed 0, the shipped seed then; on two of the three benchmarks it was
    # worse for all three seeds, so it stays off (tracker/weights/HISTORY.md; the runs before the generator fix)
    captured_fraction: float = 0.0  # share of pairs taken from the frames where the init network's own
    # track missed the tip (a fine-tune only: ``--init``), the search crop centred where the track
    # stood, the tip labelled where it lies in the crop (tracker/training/mining.py). At 0.15 in the
    # four fine-tunes, on 1000 fresh runs (161000-161999, declared beforehand) 1909 -> 2023 failed
    # frames, 55 runs better, 68 worse (tracker/weights/HISTORY.md), so it is off
    hard_negatives: int = 8  # per pair, the highest-scoring negative cells ...
    hard_negative_weight: float = 0.0  # ... weigh this much more in BCE (distractors: the other
    # end of the radiopaque segment, catheter bends); 0 is plain balanced BCE. At 1 with a margin
    # of 2 it raised the failures on both training seeds (tracker/weights/HISTORY.md), so it is off
    hard_negative_margin: int = 0  # cells around the positives left out of the hard negatives:
    # without it the strongest "negatives" are the flanks of the target's own peak
    rotation_deg: float = 30.0  # template and search turned together (the projection)
    relative_rotation_deg: float = 8.0  # the search turned further, up to this: the tip turning
    # between the template's frame and the search frame (a wire advancing round a bend, a torque)
    scale_range: float = 0.1
    intensity_range: float = 0.1
    noise_sigma: float = 6.0  # grey levels, upper bound of the per-sample Gaussian noise
    blur_sigma: float = 1.2  # upper bound of the per-sample Gaussian blur
    synthetic_cases: int = 128  # the generator's scenes are what the network generalises from:
    # seeds 5 and 2 on 32 runs failed 3.73 / 4.35 % of 384 held-out runs' frames, on 128 runs
    # 2.77 / 1.60 %, on 384 runs 2.42 / 1.85 % (tracker/weights/HISTORY.md); 40,960 pairs in all either way
    synthetic_frames: int = 60
    synthetic_size: int = 512
    validation_fraction: float = 0.125
    validation_pairs: int = 256
    seed: int = 0
    num_threads: int = 1  # on shared cores, one thread per process avoids OpenMP stalls
    grad_clip: float = 5.0
    ema_decay: float = 0.0  # > 0: the weights written are an exponential moving average of the
    # trained ones over the last ~1/(1 - decay) steps (torch's AveragedModel); 0: the last step's
    label_offset_px: float = 0.0  # how far up and left of the tip (px, in x and in y) the labels the
    # network learnt lay; the trainer puts the synthetic labels there. Every label is in pixel-corner
    # coordinates now; the synthetic ones lay half a pixel up and left until stop 37 (cv2 draws a point
    # p on pixel index p); ``make weights`` trains its first two steps at 0.5 and the last at 0. A
    # file written before has no such entry and reads as LEGACY_LABEL_OFFSET_PX. The runtime answers in
    # corner coordinates whatever the network learnt (tracker/runtime.py)

    def network_point(self, x: float, y: float) -> tuple[float, float]:
        """Where the network answers a tip at (x, y) in pixel corners: ``label_offset_px`` up and left,
        the point its crops are cut at. Everything that cuts a crop at a label for the network goes
        through this (the runtime's init, the mirror offset's fit, the tests)."""
        return x - self.label_offset_px, y - self.label_offset_px

    def label_point(self, x: float, y: float) -> tuple[float, float]:
        """The tip, in pixel corners, that the network means by an answer at (x, y): the inverse of
        ``network_point``, which the runtime's update goes through."""
        return x + self.label_offset_px, y + self.label_offset_px


# The synthetic labels' offset of every weights file written before the field above existed.
LEGACY_LABEL_OFFSET_PX = 0.5


@dataclass
class Config:
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "Config":
        config = cls()
        for section, entries in values.items():
            if section not in ("model", "train") or not isinstance(entries, Mapping):
                raise KeyError(f"unknown config section {section!r} (expected 'model' or 'train')")
            config.merge({f"{section}.{key}": value for key, value in entries.items()})
        if "label_offset_px" not in values.get("train", {}):
            config.train.label_offset_px = LEGACY_LABEL_OFFSET_PX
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
