"""A small Transformer encoder over the fused template and search features, jointly.

Tokens are the fused maps average-pooled to ``transformer_stride`` (4 x 4 template and
16 x 16 search tokens for the default crops), with 2-D sinusoidal positions (any crop
size works, including the wide re-detection crop) and a learned type embedding for
template vs search. The encoder is pre-norm multi-head self-attention plus an MLP,
written with plain matmuls so that it exports to ONNX as it is. Its output is
upsampled back and added to the fused maps: the attention adds context (which bright
blob is the tip, given the template) without blurring the fine stride-4 detail.
"""

from __future__ import annotations

import math
from typing import Callable

import torch
import torch.nn.functional as F
from torch import nn

from tracker.models.config import ModelConfig


def sinusoidal_positions(height: int, width: int, channels: int) -> torch.Tensor:
    """(height * width, channels): half the channels encode y, half x."""
    quarter = channels // 4
    frequencies = torch.exp(torch.arange(quarter, dtype=torch.float32) * (-math.log(1000.0) / max(quarter, 1)))
    ys = torch.arange(height, dtype=torch.float32)[:, None] * frequencies[None]
    xs = torch.arange(width, dtype=torch.float32)[:, None] * frequencies[None]
    y_code = torch.cat([ys.sin(), ys.cos()], dim=1)[:, None, :].expand(height, width, 2 * quarter)
    x_code = torch.cat([xs.sin(), xs.cos()], dim=1)[None, :, :].expand(height, width, 2 * quarter)
    code = torch.cat([y_code, x_code], dim=2).reshape(height * width, 4 * quarter)
    if code.shape[1] < channels:
        code = F.pad(code, (0, channels - code.shape[1]))
    return code


class EncoderLayer(nn.Module):
    def __init__(self, dim: int, heads: int, ffn: int) -> None:
        super().__init__()
        if dim % heads:
            raise ValueError(f"transformer width {dim} is not divisible by {heads} heads")
        self.heads = heads
        self.norm1 = nn.LayerNorm(dim)
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, ffn), nn.GELU(), nn.Linear(ffn, dim))

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        batch, count, dim = tokens.shape
        head_dim = dim // self.heads
        qkv = self.qkv(self.norm1(tokens)).reshape(batch, count, 3, self.heads, head_dim).permute(2, 0, 3, 1, 4)
        query, key, value = qkv[0], qkv[1], qkv[2]
        attention = torch.softmax(query @ key.transpose(-2, -1) / math.sqrt(head_dim), dim=-1)
        mixed = (attention @ value).transpose(1, 2).reshape(batch, count, dim)
        tokens = tokens + self.proj(mixed)
        return tokens + self.mlp(self.norm2(tokens))


class JointEncoder(nn.Module):
    def __init__(self, dim: int, layers: int, heads: int, ffn: int, pool: int) -> None:
        super().__init__()
        self.pool = pool
        self.type_embedding = nn.Parameter(torch.zeros(2, dim))
        self.layers = nn.ModuleList(EncoderLayer(dim, heads, ffn) for _ in range(layers))
        self.norm = nn.LayerNorm(dim)
        self.out = nn.Linear(dim, dim)
        nn.init.zeros_(self.out.weight)  # starts as the identity on the fused maps
        nn.init.zeros_(self.out.bias)

    def _tokens(self, feature: torch.Tensor, kind: int) -> tuple[torch.Tensor, tuple[int, int]]:
        pooled = F.avg_pool2d(feature, self.pool) if self.pool > 1 else feature
        height, width = pooled.shape[-2:]
        tokens = pooled.flatten(2).transpose(1, 2)
        positions = sinusoidal_positions(height, width, feature.shape[1]).to(feature.dtype)
        return tokens + positions + self.type_embedding[kind], (height, width)

    def forward(self, template: torch.Tensor, search: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        template_tokens, template_grid = self._tokens(template, 0)
        search_tokens, search_grid = self._tokens(search, 1)
        count = template_tokens.shape[1]
        tokens = torch.cat([template_tokens, search_tokens], dim=1)
        for layer in self.layers:
            tokens = layer(tokens)
        tokens = self.out(self.norm(tokens))
        outputs = []
        for part, grid, feature in ((tokens[:, :count], template_grid, template),
                                    (tokens[:, count:], search_grid, search)):
            update = part.transpose(1, 2).reshape(feature.shape[0], feature.shape[1], grid[0], grid[1])
            if self.pool > 1:
                update = F.interpolate(update, size=feature.shape[-2:], mode="bilinear", align_corners=False)
            outputs.append(feature + update)
        return outputs[0], outputs[1]


ENCODERS: dict[str, Callable[[ModelConfig], nn.Module]] = {
    "joint": lambda config: JointEncoder(config.neck_channels, config.transformer_layers, config.transformer_heads,
                                         config.transformer_ffn, config.transformer_stride // config.fuse_stride),
}


def build_encoder(config: ModelConfig) -> nn.Module:
    return ENCODERS["joint"](config)
