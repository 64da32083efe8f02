"""DEAN: directional edge attention for thin, bright-on-dark or dark-on-bright wires.

K learnable 3x3 directional kernels, initialised as the Sobel operator steered to K
orientations evenly spread over 360 degrees (0, 45, 90, 135, ... for K=8: the steered
form cos(t) Gx + sin(t) Gy, exact for every angle), are applied to the channel mean of
the feature map F; their rectified responses are K edge maps E (signed: a dark wire on
a bright background and its opposite differ). Channel attention A_c comes from global
average pooling of F and of E through a small MLP; spatial attention A_s from a 7x7
convolution over the channel mean and max of F together with E. The output is
F * A_c * A_s (both attentions are sigmoids).
"""

from __future__ import annotations

import math
from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

from tracker.models.config import ModelConfig

SOBEL_X = torch.tensor([[-1.0, 0.0, 1.0], [-2.0, 0.0, 2.0], [-1.0, 0.0, 1.0]])
SOBEL_Y = SOBEL_X.t().contiguous()


def steered_sobel(kernels: int) -> torch.Tensor:
    """(K, 1, 3, 3): the Sobel derivative along the directions k * 360 / K degrees."""
    angles = [2 * math.pi * k / kernels for k in range(kernels)]
    bank = [math.cos(a) * SOBEL_X + math.sin(a) * SOBEL_Y for a in angles]
    return torch.stack(bank).unsqueeze(1) / 4.0


class DEAN(nn.Module):
    def __init__(self, channels: int, kernels: int = 8, reduction: int = 4) -> None:
        super().__init__()
        self.directional = nn.Parameter(steered_sobel(kernels))
        hidden = max(8, channels // reduction)
        self.channel_mlp = nn.Sequential(
            nn.Linear(channels + kernels, hidden), nn.LeakyReLU(0.1, inplace=True), nn.Linear(hidden, channels),
        )
        self.spatial = nn.Conv2d(2 + kernels, 1, 7, padding=3)

    def edges(self, feature: torch.Tensor) -> torch.Tensor:
        return F.relu(F.conv2d(feature.mean(dim=1, keepdim=True), self.directional, padding=1))

    def forward(self, feature: torch.Tensor) -> torch.Tensor:
        edges = self.edges(feature)
        pooled = torch.cat([feature.mean(dim=(2, 3)), edges.mean(dim=(2, 3))], dim=1)
        channel_attention = torch.sigmoid(self.channel_mlp(pooled))[:, :, None, None]
        spatial_input = torch.cat([feature.mean(dim=1, keepdim=True), feature.amax(dim=1, keepdim=True), edges], 1)
        spatial_attention = torch.sigmoid(self.spatial(spatial_input))
        return feature * channel_attention * spatial_attention


ATTENTIONS: dict[str, Callable[[ModelConfig], nn.Module]] = {
    "dean": lambda config: DEAN(config.neck_channels, config.dean_kernels),
}


def build_attention(config: ModelConfig) -> nn.Module:
    return ATTENTIONS["dean"](config)
