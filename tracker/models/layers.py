"""Small building blocks shared by the parts of the network."""

from __future__ import annotations

from torch import nn


def group_count(channels: int, max_groups: int = 32) -> int:
    """The most groups up to ``max_groups`` that divide ``channels`` (32 where it allows)."""
    for groups in range(min(max_groups, channels), 0, -1):
        if channels % groups == 0:
            return groups
    return 1


def conv_gn_act(in_channels: int, out_channels: int, kernel: int = 3, stride: int = 1,
                max_groups: int = 32) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(in_channels, out_channels, kernel, stride, kernel // 2, bias=False),
        nn.GroupNorm(group_count(out_channels, max_groups), out_channels),
        nn.LeakyReLU(0.1, inplace=True),
    )
