"""The frequency-domain correlation equals a direct computation of the same formula."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tracker.models.correlation import FrequencyCorrelation, centred_template, dft_matrices


def direct_regularised_correlation(z: np.ndarray, x: np.ndarray, eps: float) -> np.ndarray:
    """R[n] = sum_m h[m] x[(n + m) mod N] with h the inverse DFT of Z / (|Z|^2 + reg),
    the DFT written out as sums over exp(-2 pi i k n / N) (no FFT)."""
    channels, height, width = x.shape
    h, w = z.shape[-2:]
    out = np.zeros_like(x, dtype=np.float64)
    ky, kx = np.arange(height), np.arange(width)
    dft_h = np.exp(-2j * np.pi * np.outer(ky, ky) / height)
    dft_w = np.exp(-2j * np.pi * np.outer(kx, kx) / width)
    for c in range(channels):
        padded = np.zeros((height, width))
        padded[:h, :w] = z[c]
        padded = np.roll(padded, (-(h // 2), -(w // 2)), axis=(0, 1))
        spectrum = dft_h @ padded @ dft_w
        power = np.abs(spectrum) ** 2
        regularised = spectrum / (power + eps * power.mean() + 1e-6)
        kernel = (np.conj(dft_h) @ regularised @ np.conj(dft_w)).real / (height * width)
        for n_y in range(height):
            for n_x in range(width):
                rows = (n_y + np.arange(height)) % height
                cols = (n_x + np.arange(width)) % width
                out[c, n_y, n_x] = np.sum(kernel * x[c][np.ix_(rows, cols)])
    return out


@pytest.mark.parametrize("eps", [0.01, 0.5])
def test_dft_matmul_equals_direct_computation(eps):
    rng = np.random.default_rng(1)
    z = rng.normal(size=(3, 4, 4))
    x = rng.normal(size=(3, 12, 12))
    expected = direct_regularised_correlation(z, x, eps)
    module = FrequencyCorrelation(eps, "dft")
    got = module(torch.tensor(z[None], dtype=torch.float64), torch.tensor(x[None], dtype=torch.float64))[0].numpy()
    np.testing.assert_allclose(got, expected, atol=1e-8)


def test_dft_matmul_equals_torch_fft():
    torch.manual_seed(0)
    z, x = torch.randn(2, 5, 8, 8), torch.randn(2, 5, 32, 32)
    by_matmul = FrequencyCorrelation(0.1, "dft")(z, x)
    by_fft = FrequencyCorrelation(0.1, "fft")(z, x)
    torch.testing.assert_close(by_matmul, by_fft, atol=1e-4, rtol=1e-4)


def test_response_peaks_where_the_template_sits_in_the_search_map():
    torch.manual_seed(3)
    x = torch.randn(1, 4, 32, 32)
    top, left = 11, 17  # the template's top-left corner in the search map
    z = x[:, :, top:top + 8, left:left + 8].clone()
    response = FrequencyCorrelation(0.1, "dft")(z, x).sum(dim=1)[0]
    row, col = divmod(int(response.argmax()), 32)
    assert (row, col) == (top + 4, left + 4)  # the template's centre cell (h // 2, w // 2)


def test_gradients_reach_both_inputs():
    z = torch.randn(1, 2, 4, 4, requires_grad=True)
    x = torch.randn(1, 2, 16, 16, requires_grad=True)
    FrequencyCorrelation(0.1, "dft")(z, x).square().sum().backward()
    assert z.grad.abs().sum() > 0 and x.grad.abs().sum() > 0


def test_helpers():
    cos, sin = dft_matrices(8)
    spectrum = torch.fft.fft(torch.eye(8, dtype=torch.complex64))
    torch.testing.assert_close(cos, spectrum.real, atol=1e-5, rtol=0)
    torch.testing.assert_close(-sin, spectrum.imag, atol=1e-5, rtol=0)
    padded = centred_template(torch.arange(16.0).reshape(1, 1, 4, 4), 8, 8)
    assert padded[0, 0, 0, 0] == 10.0  # cell (2, 2) of the template moved to the origin
    with pytest.raises(ValueError):
        FrequencyCorrelation(0.1, "wavelet")
