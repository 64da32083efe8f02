"""Inference-time folding of BatchNorm into the convolution before it.

After folding, ``bn`` modules become identities: one pass over the data less per layer.
Only for eval mode (the folded statistics are the running ones).
"""

from __future__ import annotations

import torch
from torch import nn


def fold_conv_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding,
                      conv.dilation, conv.groups, bias=True).to(conv.weight.device)
    scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
    with torch.no_grad():
        fused.weight.copy_(conv.weight * scale[:, None, None, None])
        bias = conv.bias if conv.bias is not None else torch.zeros_like(bn.running_mean)
        fused.bias.copy_((bias - bn.running_mean) * scale + bn.bias)
    return fused


def fuse_batchnorm(module: nn.Module) -> nn.Module:
    """Fold every Conv2d directly followed by a BatchNorm2d (in a Sequential, or as
    ``convN``/``bnN`` attribute pairs of a block). Returns the module, changed in place."""
    for child in module.children():
        fuse_batchnorm(child)
    if isinstance(module, nn.Sequential):
        for index in range(len(module) - 1):
            if isinstance(module[index], nn.Conv2d) and isinstance(module[index + 1], nn.BatchNorm2d):
                module[index] = fold_conv_bn(module[index], module[index + 1])
                module[index + 1] = nn.Identity()
    for number in range(1, 4):
        conv, bn = getattr(module, f"conv{number}", None), getattr(module, f"bn{number}", None)
        if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
            setattr(module, f"conv{number}", fold_conv_bn(conv, bn))
            setattr(module, f"bn{number}", nn.Identity())
    return module
