"""Adjustment layers for the L=4 levels and their fusion at one stride.

Each level gets a 1x1 convolution to the neck's width, GroupNorm (32 groups where the
channel count allows) and LeakyReLU; finer levels are average-pooled and coarser ones
bilinearly upsampled to ``fuse_stride``, summed and smoothed by a 3x3 convolution.
"""

from __future__ import annotations

from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

from tracker.models.config import ModelConfig
from tracker.models.layers import conv_gn_act


class AdjustFuse(nn.Module):
    def __init__(self, in_channels: tuple[int, ...], strides: tuple[int, ...], out_channels: int,
                 fuse_stride: int, max_groups: int = 32) -> None:
        super().__init__()
        self.adjust = nn.ModuleList(conv_gn_act(c, out_channels, 1, max_groups=max_groups) for c in in_channels)
        self.strides = strides
        self.fuse_stride = fuse_stride
        self.smooth = conv_gn_act(out_channels, out_channels, 3, max_groups=max_groups)
        self.out_channels = out_channels

    def forward(self, features: list[torch.Tensor], size: tuple[int, int]) -> torch.Tensor:
        """``size``: the (height, width) of the fused map, input size // fuse_stride."""
        fused = None
        for layer, stride, feature in zip(self.adjust, self.strides, features):
            level = layer(feature)
            if stride < self.fuse_stride:
                level = F.avg_pool2d(level, self.fuse_stride // stride)
            elif stride > self.fuse_stride:
                level = F.interpolate(level, size=size, mode="bilinear", align_corners=False)
            fused = level if fused is None else fused + level
        return self.smooth(fused)


NECKS: dict[str, Callable[..., nn.Module]] = {"adjust_fuse": AdjustFuse}


def build_neck(config: ModelConfig, in_channels: tuple[int, ...], strides: tuple[int, ...]) -> nn.Module:
    return NECKS["adjust_fuse"](in_channels, strides, config.neck_channels, config.fuse_stride,
                                config.group_norm_groups)
