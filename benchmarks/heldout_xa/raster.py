"""Line integrals of attenuation on the pixel grid.

Tubes and wires: a centreline sampled densely is splatted (bilinear, weight = the sample's
3-D arc length in mm) and convolved with a disc of the tube's projected radius. For a straight
cylinder this gives exactly the chord length through it, 2 * sqrt(r^2 - d^2), at distance d
from the axis, and a sample's 3-D weight makes a segment seen end-on denser, as it is. A hollow
tube is the outer disc minus the inner one (so its two walls project denser than its lumen),
a marker band a short hollow tube, a face-on electrode a disc splatted with its thickness.

Vessels change radius from sample to sample: each sample is shared between the two nearest
of a geometric series of radius classes, the wide classes drawn at half the resolution.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

_SUPERSAMPLE = 8


@lru_cache(maxsize=512)
def disc_kernel(radius_px: float) -> np.ndarray:
    """Share of each pixel covered by a disc of ``radius_px`` centred on the middle pixel."""
    half = int(np.ceil(radius_px + 0.5))
    size = 2 * half + 1
    offsets = (np.arange(size * _SUPERSAMPLE) + 0.5) / _SUPERSAMPLE - half - 0.5
    x, y = np.meshgrid(offsets, offsets)
    inside = (x ** 2 + y ** 2 <= radius_px ** 2).astype(np.float32)
    kernel = inside.reshape(size, _SUPERSAMPLE, size, _SUPERSAMPLE).mean(axis=(1, 3))
    if kernel.sum() == 0:  # thinner than the supersampling: all of its area in the middle pixel
        kernel[half, half] = np.pi * radius_px ** 2
    return kernel.astype(np.float32)


def tube_kernel(rings: list[tuple[float, float]]) -> np.ndarray:
    """Sum of discs ``(radius_px, attenuation per mm)``: a solid rod is one ring, a hollow tube
    its outer disc at the wall's attenuation plus the inner disc at (lumen - wall)."""
    half = max(int(np.ceil(radius + 0.5)) for radius, _ in rings)
    kernel = np.zeros((2 * half + 1, 2 * half + 1), np.float32)
    for radius, mu in rings:
        disc = disc_kernel(round(float(radius), 3))
        h = disc.shape[0] // 2
        kernel[half - h:half + h + 1, half - h:half + h + 1] += mu * disc
    return kernel


def splat_convolve(layer: np.ndarray, uv: np.ndarray, weights: np.ndarray, kernel: np.ndarray) -> None:
    """Add ``kernel`` convolved with the bilinear splat of samples ``uv`` (pixel corners) to ``layer``."""
    if len(uv) == 0:
        return
    height, width = layer.shape
    pad = kernel.shape[0] // 2 + 2
    x = uv[:, 0] - 0.5
    y = uv[:, 1] - 0.5
    keep = (x > -pad) & (x < width + pad) & (y > -pad) & (y < height + pad)
    if not keep.any():
        return
    x, y, weights = x[keep], y[keep], weights[keep]
    x0 = max(int(np.floor(x.min())) - pad, -pad)
    y0 = max(int(np.floor(y.min())) - pad, -pad)
    x1 = min(int(np.ceil(x.max())) + pad + 1, width + pad)
    y1 = min(int(np.ceil(y.max())) + pad + 1, height + pad)
    w, h = x1 - x0, y1 - y0
    ix = np.floor(x).astype(np.int64)
    iy = np.floor(y).astype(np.int64)
    fx = (x - ix).astype(np.float64)
    fy = (y - iy).astype(np.float64)
    ix -= x0
    iy -= y0
    index = np.concatenate([iy * w + ix, iy * w + ix + 1, (iy + 1) * w + ix, (iy + 1) * w + ix + 1])
    share = np.concatenate([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]) * np.tile(weights, 4)
    accumulated = np.bincount(index, share, minlength=w * h)[: w * h].reshape(h, w).astype(np.float32)
    blurred = cv2.filter2D(accumulated, -1, kernel, borderType=cv2.BORDER_CONSTANT)
    cx0, cy0 = max(x0, 0), max(y0, 0)
    cx1, cy1 = min(x1, width), min(y1, height)
    if cx1 > cx0 and cy1 > cy0:
        layer[cy0:cy1, cx0:cx1] += blurred[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0]


def arc_weights(points: np.ndarray) -> np.ndarray:
    """Per sample, the 3-D length of polyline it stands for (half of each neighbouring step)."""
    if len(points) < 2:
        return np.ones(len(points))
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    weights = np.zeros(len(points))
    weights[:-1] += 0.5 * steps
    weights[1:] += 0.5 * steps
    return weights


_CLASS_BASE = 0.6  # px: radius of the thinnest class
_CLASS_RATIO = 1.5  # each class 1.5 times wider than the one before
_HALF_RES_FROM = 3.0  # px: classes this wide are drawn at half the resolution (they are smooth)


def render_vessels(layer: np.ndarray, uv: np.ndarray, radius_px: np.ndarray, weights: np.ndarray) -> None:
    """Add tubes whose radius changes from sample to sample: each sample's weight (3-D arc length in
    mm x attenuation per mm) is shared between the two radius classes around its radius and every
    class is convolved with its disc, so overlapping vessels add up and a tapering vessel tapers."""
    height, width = layer.shape
    keep = (weights > 0) & (uv[:, 0] > -20) & (uv[:, 0] < width + 20) & (uv[:, 1] > -20) & (uv[:, 1] < height + 20)
    if not keep.any():
        return
    uv, radius_px, weights = uv[keep], np.maximum(radius_px[keep], _CLASS_BASE), weights[keep]
    position = np.log(radius_px / _CLASS_BASE) / np.log(_CLASS_RATIO)
    lower = np.floor(position).astype(int)
    upper_share = position - lower
    half = None
    for k in range(int(lower.max()) + 2):
        share = np.where(lower == k, 1 - upper_share, 0.0) + np.where(lower == k - 1, upper_share, 0.0)
        chosen = share > 1e-6
        if not chosen.any():
            continue
        radius = _CLASS_BASE * _CLASS_RATIO ** k
        if radius < _HALF_RES_FROM:
            splat_convolve(layer, uv[chosen], weights[chosen] * share[chosen], tube_kernel([(radius, 1.0)]))
            continue
        if half is None:
            half = np.zeros(((height + 1) // 2, (width + 1) // 2), np.float32)
        splat_convolve(half, uv[chosen] / 2.0, weights[chosen] * share[chosen], tube_kernel([(radius / 2.0, 1.0)]))
    if half is not None:
        layer += cv2.resize(half, (width, height), interpolation=cv2.INTER_LINEAR)[:height, :width]


def soft_noise(rng: np.random.Generator, size: int, exponent: float, low_cut_px: float = 2.0) -> np.ndarray:
    """Zero-mean, unit-std noise with a 1/f**exponent amplitude spectrum (an FFT once per run;
    smooth textures are made at a lower resolution and enlarged)."""
    factor = 1
    while low_cut_px / factor >= 6 and size // (2 * factor) >= 64:
        factor *= 2
    if factor > 1:
        small = soft_noise(rng, size // factor, exponent, low_cut_px / factor)
        return cv2.resize(small, (size, size), interpolation=cv2.INTER_CUBIC)
    spectrum = rng.standard_normal((size, size)) + 1j * rng.standard_normal((size, size))
    fy = np.fft.fftfreq(size)[:, None]
    fx = np.fft.fftfreq(size)[None, :]
    radius = np.sqrt(fx ** 2 + fy ** 2)
    radius[0, 0] = 1.0
    shaped = spectrum / radius ** exponent * np.exp(-(radius * low_cut_px) ** 2)
    shaped[0, 0] = 0
    field = np.fft.ifft2(shaped).real
    return ((field - field.mean()) / (field.std() + 1e-9)).astype(np.float32)
