"""Anchor-free heads: classification, centerness and box regression at the response stride.

One shared tower (3x3 conv, GroupNorm, LeakyReLU) over the correlation responses
concatenated with the search features, then a 1x1 convolution to six maps:

- ``cls``: logit that the target's centre is near this cell;
- ``ctr``: centerness logit, how close (Gaussian of the distance) the cell is to it;
- ``offset`` (2): the centre's position relative to the cell's grid point, in cells,
  which is where the sub-pixel precision comes from;
- ``size`` (2): log of the box width and height over ``SIZE_REFERENCE`` px.

Cell (i, j) has its grid point at (stride * j, stride * i) in search-crop pixels (see
correlation.py for why it is the corner, not the centre, of the cell).
"""

from __future__ import annotations

import math
from typing import Callable

import torch
from torch import nn

from tracker.models.config import ModelConfig
from tracker.models.layers import conv_gn_act

SIZE_REFERENCE = 16.0


class TrackingHead(nn.Module):
    def __init__(self, in_channels: int, channels: int, layers: int, max_groups: int = 32) -> None:
        super().__init__()
        tower = []
        for index in range(layers):
            tower.append(conv_gn_act(in_channels if index == 0 else channels, channels, 3, max_groups=max_groups))
        self.tower = nn.Sequential(*tower)
        self.predict = nn.Conv2d(channels, 6, 1)
        nn.init.normal_(self.predict.weight, std=0.01)
        nn.init.zeros_(self.predict.bias)
        with torch.no_grad():
            self.predict.bias[0] = -math.log(99.0)  # prior 0.01 that a cell is positive

    def forward(self, features: torch.Tensor) -> dict[str, torch.Tensor]:
        out = self.predict(self.tower(features))
        return {"cls": out[:, 0:1], "ctr": out[:, 1:2], "offset": out[:, 2:4], "size": out[:, 4:6]}


HEADS: dict[str, Callable[[ModelConfig], nn.Module]] = {
    "anchor_free": lambda config: TrackingHead(2 * config.neck_channels, config.head_channels, config.head_layers,
                                               config.group_norm_groups),
}


def build_head(config: ModelConfig) -> nn.Module:
    return HEADS["anchor_free"](config)
