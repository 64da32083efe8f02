"""The Siamese network: shared backbone, neck and DEAN for template and search crops.

``template(z)`` computes the template's features once; ``track(template_features, x)``
answers for each search crop (the head's maps, and ``features``: the crop's own features, before
the template is seen, for a case's online filter, tracker/case_filter.py); ``forward(z, x)`` does both (training). Crops are grey
values as the frames hold them (0-255, float), shaped (B, 1, size, size); the network
normalises them itself (``ModelConfig.input_norm``), so its exported graph does too.
"""

from __future__ import annotations

import torch
from torch import nn

from tracker.models.backbone import build_backbone
from tracker.models.config import ModelConfig
from tracker.models.correlation import build_correlation
from tracker.models.dean import build_attention
from tracker.models.heads import SIZE_REFERENCE, build_head
from tracker.models.neck import build_neck
from tracker.models.transformer import build_encoder


CROP_STD_FLOOR = 8.0  # grey levels: a flat crop is not stretched into noise


def normalise_crop(pixels: torch.Tensor, input_norm: str = "fixed") -> torch.Tensor:
    """Grey values (0-255) to roughly zero mean, unit spread: "fixed", the same map for every crop;
    "crop", each crop by its own mean and spread, so that the gain, offset and window of the run
    (the display mapping, the dose) do not reach the network."""
    if input_norm == "crop":
        mean = pixels.mean(dim=(-2, -1), keepdim=True)
        spread = pixels.std(dim=(-2, -1), keepdim=True).clamp(min=CROP_STD_FLOOR)
        return (pixels - mean) / spread
    return (pixels - 128.0) / 64.0


class SiameseNet(nn.Module):
    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.backbone = build_backbone(config)
        self.neck = build_neck(config, self.backbone.channels, self.backbone.strides)
        self.attention = build_attention(config)
        self.encoder = build_encoder(config)
        self.correlation = build_correlation(config)
        self.head = build_head(config)
        self.stride = config.fuse_stride

    def features(self, crop: torch.Tensor) -> torch.Tensor:
        size = (crop.shape[-2] // self.stride, crop.shape[-1] // self.stride)
        crop = normalise_crop(crop, self.config.input_norm)
        return self.attention(self.neck(self.backbone(crop), size))

    def template(self, z: torch.Tensor) -> torch.Tensor:
        return self.features(z)

    def track(self, template_features: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        search_features = self.features(x)
        template_encoded, search_encoded = self.encoder(template_features, search_features)
        response = self.correlation(template_encoded, search_encoded)
        return {**self.head(torch.cat([response, search_encoded], dim=1)), "features": search_features}

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.track(self.template(z), x)


def grid_points(height: int, width: int, stride: int, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
    """Crop-pixel coordinates (x, y) of every cell's grid point, each (height, width)."""
    ys = torch.arange(height, dtype=torch.float32, device=device) * stride
    xs = torch.arange(width, dtype=torch.float32, device=device) * stride
    return xs[None, :].expand(height, width), ys[:, None].expand(height, width)


def decode(outputs: dict[str, torch.Tensor], stride: int) -> dict[str, torch.Tensor]:
    """Per cell: score in [0, 1], predicted centre (cx, cy) and size (w, h) in crop pixels."""
    cls = outputs["cls"][:, 0]
    height, width = cls.shape[-2:]
    grid_x, grid_y = grid_points(height, width, stride, cls.device)
    score = torch.sigmoid(cls) * torch.sigmoid(outputs["ctr"][:, 0])
    center_x = grid_x + outputs["offset"][:, 0] * stride
    center_y = grid_y + outputs["offset"][:, 1] * stride
    size = torch.exp(outputs["size"].clamp(-3.0, 3.0)) * SIZE_REFERENCE
    return {"score": score, "cls": torch.sigmoid(cls), "cx": center_x, "cy": center_y,
            "w": size[:, 0], "h": size[:, 1]}


def build_model(config: ModelConfig | None = None) -> SiameseNet:
    return SiameseNet(config or ModelConfig())


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
