"""Backbones: each returns L=4 feature maps and declares their channels and strides.

``resnet18`` and ``resnet50`` follow He et al. (torchvision's layout, written here from
scratch because torchvision is not a dependency and ImageNet weights cannot be fetched):
levels are layer1..layer4 at strides 4, 8, 16 and 16 (layer4 dilated). ``light`` is the default for two
CPU cores: four residual stages at strides 2, 4, 8 and 16, narrow enough to track a
128 x 128 search crop in a few milliseconds. All take one grey channel.
"""

from __future__ import annotations

from typing import Callable

import torch
from torch import nn

from tracker.models.config import ModelConfig


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, in_channels: int, channels: int, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, channels, 3, stride, dilation, dilation=dilation, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)
        self.act = nn.LeakyReLU(0.1, inplace=True)
        self.shortcut = None
        if stride != 1 or in_channels != channels:
            self.shortcut = nn.Sequential(nn.Conv2d(in_channels, channels, 1, stride, bias=False),
                                          nn.BatchNorm2d(channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.shortcut is None else self.shortcut(x)
        out = self.act(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.act(out + identity)


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, in_channels: int, channels: int, stride: int = 1, dilation: int = 1) -> None:
        super().__init__()
        out_channels = channels * self.expansion
        self.conv1 = nn.Conv2d(in_channels, channels, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, stride, dilation, dilation=dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)
        self.conv3 = nn.Conv2d(channels, out_channels, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out_channels)
        self.act = nn.ReLU(inplace=True)
        self.shortcut = None
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(nn.Conv2d(in_channels, out_channels, 1, stride, bias=False),
                                          nn.BatchNorm2d(out_channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.shortcut is None else self.shortcut(x)
        out = self.act(self.bn1(self.conv1(x)))
        out = self.act(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.act(out + identity)


class ResNet(nn.Module):
    def __init__(self, block: type, layers: tuple[int, int, int, int]) -> None:
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(1, 64, 7, 2, 3, bias=False), nn.BatchNorm2d(64), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        widths = (64, 128, 256, 512)
        in_channels = 64
        stages = []
        for index, (width, count) in enumerate(zip(widths, layers)):
            # layer4 is dilated instead of strided (as pysot does): a 32 px template would
            # otherwise shrink to a single cell at stride 32.
            stride, dilation = (1, 1) if index == 0 else ((1, 2) if index == 3 else (2, 1))
            blocks = [block(in_channels, width, stride, dilation)]
            in_channels = width * block.expansion
            blocks += [block(in_channels, width, 1, dilation) for _ in range(count - 1)]
            stages.append(nn.Sequential(*blocks))
        self.stages = nn.ModuleList(stages)
        self.channels = tuple(w * block.expansion for w in widths)
        self.strides = (4, 8, 16, 16)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem(x)
        features = []
        for stage in self.stages:
            x = stage(x)
            features.append(x)
        return features


class LightBackbone(nn.Module):
    """A narrow residual net: stem at stride 2, then one block per stride 4, 8 and 16."""

    def __init__(self, width: int = 16) -> None:
        super().__init__()
        widths = (width, width * 3 // 2, width * 2, width * 3)
        self.stem = nn.Sequential(
            nn.Conv2d(1, widths[0], 3, 2, 1, bias=False), nn.BatchNorm2d(widths[0]),
            nn.LeakyReLU(0.1, inplace=True),
            nn.Conv2d(widths[0], widths[0], 3, 1, 1, bias=False), nn.BatchNorm2d(widths[0]),
            nn.LeakyReLU(0.1, inplace=True),
        )
        self.stages = nn.ModuleList([
            nn.Sequential(BasicBlock(widths[0], widths[1], 2)),
            nn.Sequential(BasicBlock(widths[1], widths[2], 2), BasicBlock(widths[2], widths[2])),
            nn.Sequential(BasicBlock(widths[2], widths[3], 2)),
        ])
        self.channels = widths
        self.strides = (2, 4, 8, 16)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = self.stem(x)
        features = [x]
        for stage in self.stages:
            x = stage(x)
            features.append(x)
        return features


BACKBONES: dict[str, Callable[[ModelConfig], nn.Module]] = {
    "light": lambda config: LightBackbone(config.backbone_width),
    "resnet18": lambda config: ResNet(BasicBlock, (2, 2, 2, 2)),
    "resnet50": lambda config: ResNet(Bottleneck, (3, 4, 6, 3)),
}


def build_backbone(config: ModelConfig) -> nn.Module:
    if config.backbone not in BACKBONES:
        raise KeyError(f"unknown backbone {config.backbone!r}; choose one of {', '.join(BACKBONES)}")
    return BACKBONES[config.backbone](config)
