"""Regularised frequency-domain cross-correlation, per channel.

For a template feature z (C, h, w) and a search feature x (C, H, W), each channel c is
correlated on its own (depthwise):

    R_c = IDFT( conj(Z_c) * X_c / (|Z_c|^2 + eps * mean_f |Z_c|^2) )

with Z_c the DFT of z_c zero-padded to H x W and circularly shifted so that the
template's centre cell sits at index (0, 0): R_c[n] then peaks where the target's centre
is at cell n of the search map. The regulariser is relative to the template's mean
spectral power (the same eps works at any feature scale; eps -> 0 tends to phase
correlation, eps -> inf to plain correlation up to a factor). The C response maps go on
to the heads, which mix channels.

Two implementations of the same formula: ``dft`` uses real matmuls with precomputed
cos/sin DFT matrices (exports to ONNX, and fast for maps this small) and ``fft`` uses
torch.fft. Circular: a target within h/2 cells of the search map's border wraps around;
the search crop is large enough that the tracked tip is never there.
"""

from __future__ import annotations

import math
from typing import Callable

import torch
from torch import nn

from tracker.models.config import ModelConfig


def dft_matrices(size: int, dtype: torch.dtype = torch.float32) -> tuple[torch.Tensor, torch.Tensor]:
    index = torch.arange(size, dtype=torch.float64)
    angle = 2 * math.pi * torch.outer(index, index) / size
    return torch.cos(angle).to(dtype), torch.sin(angle).to(dtype)


def centred_template(z: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Zero-pad z to (height, width) with its centre cell (h//2, w//2) moved to (0, 0)."""
    h, w = int(z.shape[-2]), int(z.shape[-1])
    padded = torch.nn.functional.pad(z, (0, width - w, 0, height - h))
    # A circular shift by (-h//2, -w//2), as slices (torch.roll does not trace to ONNX here).
    padded = torch.cat([padded[..., h // 2:, :], padded[..., : h // 2, :]], dim=-2)
    return torch.cat([padded[..., :, w // 2:], padded[..., :, : w // 2]], dim=-1)


class FrequencyCorrelation(nn.Module):
    def __init__(self, eps: float = 0.1, implementation: str = "dft") -> None:
        super().__init__()
        if implementation not in ("dft", "fft"):
            raise ValueError(f"unknown correlation implementation {implementation!r} (dft or fft)")
        self.eps = eps
        self.implementation = implementation
        self._matrices: dict[tuple[int, str, torch.dtype], tuple[torch.Tensor, torch.Tensor]] = {}

    def _dft(self, size: int, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        key = (size, str(like.device), like.dtype)
        if key not in self._matrices:
            cos, sin = dft_matrices(size, like.dtype)
            self._matrices[key] = (cos.to(like.device), sin.to(like.device))
        return self._matrices[key]

    def forward(self, z: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        height, width = int(x.shape[-2]), int(x.shape[-1])
        zp = centred_template(z, height, width)
        if self.implementation == "fft":
            return self._fft(zp, x)
        return self._matmul(zp, x)

    def _regulariser(self, power: torch.Tensor) -> torch.Tensor:
        return power + self.eps * power.mean(dim=(-2, -1), keepdim=True) + 1e-6

    def _fft(self, zp: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        template_spectrum = torch.fft.fft2(zp)
        search_spectrum = torch.fft.fft2(x)
        power = template_spectrum.real ** 2 + template_spectrum.imag ** 2
        product = template_spectrum.conj() * search_spectrum / self._regulariser(power)
        return torch.fft.ifft2(product).real

    def _matmul(self, zp: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        height, width = int(x.shape[-2]), int(x.shape[-1])
        cos_h, sin_h = self._dft(height, x)
        cos_w, sin_w = self._dft(width, x)
        z_real, z_imag = _forward_dft(zp, cos_h, sin_h, cos_w, sin_w)
        x_real, x_imag = _forward_dft(x, cos_h, sin_h, cos_w, sin_w)
        denominator = self._regulariser(z_real * z_real + z_imag * z_imag)
        product_real = (z_real * x_real + z_imag * x_imag) / denominator
        product_imag = (z_real * x_imag - z_imag * x_real) / denominator
        # Inverse: (C + iS) P (C + iS) / (H W), real part only (the result is real).
        b_real = product_real @ cos_w - product_imag @ sin_w
        b_imag = product_real @ sin_w + product_imag @ cos_w
        return (cos_h @ b_real - sin_h @ b_imag) / (height * width)


def _forward_dft(signal: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, cos_w: torch.Tensor,
                 sin_w: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(C - iS) s (C - iS) for a real s, as (real, imaginary); DFT matrices are symmetric."""
    a_real = signal @ cos_w
    a_imag = -(signal @ sin_w)
    return cos_h @ a_real + sin_h @ a_imag, cos_h @ a_imag - sin_h @ a_real


CORRELATIONS: dict[str, Callable[[ModelConfig], nn.Module]] = {
    "dft": lambda config: FrequencyCorrelation(config.correlation_eps, "dft"),
    "fft": lambda config: FrequencyCorrelation(config.correlation_eps, "fft"),
}


def build_correlation(config: ModelConfig) -> nn.Module:
    if config.correlation not in CORRELATIONS:
        raise KeyError(f"unknown correlation {config.correlation!r}; choose one of {', '.join(CORRELATIONS)}")
    return CORRELATIONS[config.correlation](config)
