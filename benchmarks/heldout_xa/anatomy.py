"""The chest behind the heart, as line integrals of attenuation in the image plane.

Built once per run and moved every frame as three rigid layers: the chest wall (soft tissue,
lungs and their vascular markings, ribs) rides on a part of the breath, the diaphragm with the
liver and the stomach bubble on all of it, the spine stays. Bones are hollow: a rib is an
elliptical tube of cortex round marrow, a vertebral body a cylinder with a cortical shell and
dense end plates, so their edges project brighter than their middle, as in real radiographs.
The heart's own shadow is not here: it is the projected heart ellipsoid (geometry.py).

``background`` (a family) decides what lies under the target: the spine, the dome of the
diaphragm, a rib's edge, an open lung field (the heart shadow faint), or just the heart.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from benchmarks.heldout_xa.raster import arc_weights, render_vessels, soft_noise, splat_convolve, tube_kernel


@dataclass
class Chest:
    wall: np.ndarray  # moves with the chest's share of the breath
    diaphragm: np.ndarray  # moves with the whole breath
    spine: np.ndarray  # static
    heart_mu: float  # attenuation per mm of heart (against the lung it displaces)
    features: dict  # where the drawn structures lie, for the ground truth's notes


def _distance_to_curve(shape: tuple[int, int], curves: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Distance (px) from every pixel to the nearest of ``curves``, and which curve it is."""
    seeds = np.full(shape, 255, np.uint8)
    owner = np.zeros(shape, np.int32)
    for number, curve in enumerate(curves, start=1):
        pts = np.round(curve - 0.5).astype(np.int32)
        ok = (pts[:, 0] >= 0) & (pts[:, 0] < shape[1]) & (pts[:, 1] >= 0) & (pts[:, 1] < shape[0])
        seeds[pts[ok, 1], pts[ok, 0]] = 0
        owner[pts[ok, 1], pts[ok, 0]] = number
    distance, labels = cv2.distanceTransformWithLabels(seeds, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL)
    zero = seeds == 0
    lut = np.zeros(int(labels.max()) + 1, np.int32)
    lut[labels[zero]] = owner[zero]
    return distance, lut[labels]


def _hollow_profile(distance: np.ndarray, half: float, depth: float, cortex: float, mu_cortex: float,
                    mu_marrow: float) -> np.ndarray:
    """Attenuation through an elliptical bone cross-section (semi-axes ``half`` across the image,
    ``depth`` along the ray) with a cortex; all lengths in mm, ``distance`` from the bone's axis."""
    outer = 2 * depth * np.sqrt(np.maximum(1 - (distance / half) ** 2, 0))
    inner_half, inner_depth = max(half - cortex, 0.5), max(depth - cortex, 0.5)
    inner = 2 * inner_depth * np.sqrt(np.maximum(1 - (distance / inner_half) ** 2, 0))
    return mu_cortex * (outer - inner) + mu_marrow * inner


def _ribs(rng, size: int, px_per_mm: float, target: np.ndarray, through_target: bool) -> tuple[np.ndarray, list]:
    """Posterior ribs (sloping one way) and fainter anterior ribs (the other), each its own curve,
    width and density."""
    layer = np.zeros((size, size), np.float32)
    notes = []
    tilt = rng.uniform(0.25, 0.6) * rng.choice([-1, 1])
    x = np.linspace(-0.3 * size, 1.3 * size, 300)
    for kind, density, slope in (("posterior", rng.uniform(0.002, 0.004), tilt), ("anterior", rng.uniform(0.001, 0.002),
                                                                                     -0.8 * tilt)):
        spacing = rng.uniform(26, 36) * px_per_mm * (1.0 if kind == "posterior" else 1.3)
        row = (target[1] if through_target and kind == "posterior" else rng.uniform(0, spacing)) - 3 * spacing
        curves = []
        while row < 1.3 * size:
            bend = rng.uniform(0.3, 1.3) / size * (1 if kind == "posterior" else -1)
            own = slope + rng.normal(0, 0.05)
            y = row + np.tan(own) * (x - size / 2) + bend * (x - rng.uniform(0.2, 0.8) * size) ** 2
            curves.append(np.stack([x, y], axis=1))
            row += spacing * rng.uniform(0.85, 1.15)
        for curve in curves:
            distance, _ = _distance_to_curve((size, size), [curve])
            half, depth, cortex = rng.uniform(4.0, 6.5), rng.uniform(4, 7), rng.uniform(0.8, 1.5)
            strength = density * rng.uniform(0.5, 1.2)
            layer += _hollow_profile(distance / px_per_mm, half, depth, cortex, 3 * strength, strength).astype(np.float32)
        notes.append(kind)
    return cv2.GaussianBlur(layer, (0, 0), 0.8 * px_per_mm), notes


def _spine(rng, size: int, px_per_mm: float, x_centre: float, tilt: float) -> np.ndarray:
    """Vertebral bodies with end plates and discs, pedicles as rings."""
    coords = np.arange(size, dtype=np.float32) + 0.5
    x, y = np.meshgrid(coords, coords)
    across = (x - x_centre) - np.tan(tilt) * (y - size / 2)
    half = rng.uniform(18, 24)
    depth = rng.uniform(14, 18)
    body = _hollow_profile(np.abs(across) / px_per_mm, half, depth, 1.2, 0.018, 0.005)
    period = rng.uniform(26, 32) * px_per_mm
    disc = rng.uniform(5, 8) * px_per_mm
    along = np.mod(y * np.cos(tilt) + x * np.sin(tilt) + rng.uniform(0, period), period)
    in_disc = np.clip((disc / 2 - np.abs(along - period / 2)) / (0.8 * px_per_mm), 0, 1)
    plates = np.exp(-((np.abs(along - period / 2) - disc / 2) / (0.9 * px_per_mm)) ** 2)
    spine = body * (1 - 0.4 * in_disc) + 0.06 * plates * (np.abs(across) < half * px_per_mm)
    layer = spine.astype(np.float32)
    for sign in (-1, 1):  # pedicles: dense rings near the top of each body
        for row in np.arange(-period, size + period, period):
            centre = np.array([x_centre + sign * 0.65 * half * px_per_mm, row + rng.uniform(-1, 1) * px_per_mm])
            angle = np.linspace(0, 2 * np.pi, 120)
            ring = centre + np.stack([4.5 * np.cos(angle), 6.5 * np.sin(angle)], axis=1) * px_per_mm
            ring = np.vstack([ring, ring[:1]])
            points = np.concatenate([ring, np.zeros((len(ring), 1))], axis=1) / px_per_mm
            kernel = tube_kernel([(1.2 * px_per_mm, 0.02)])
            splat_convolve(layer, ring, arc_weights(points), kernel)
    return cv2.GaussianBlur(layer, (0, 0), 3.0 * px_per_mm)


def _lung_markings(rng, size: int, px_per_mm: float, hilum: np.ndarray) -> np.ndarray:
    """Pulmonary vessels: branching, tapering lines fanning out from the hilum."""
    layer = np.zeros((size, size), np.float32)
    stack = [(hilum + rng.normal(0, 20, 2) * px_per_mm, rng.uniform(0, 2 * np.pi), rng.uniform(1.0, 1.8), 0)
             for _ in range(int(rng.integers(7, 12)))]
    points, radii, weights = [], [], []
    step = 0.4  # px
    while stack:
        start, heading, radius, depth = stack.pop()
        length = rng.uniform(25, 60) * px_per_mm / (1 + 0.4 * depth)
        count = max(int(length / step), 4)
        angles = heading + np.cumsum(rng.normal(0, 0.02, count))
        pts = start + np.cumsum(np.stack([np.cos(angles), np.sin(angles)], axis=1) * step, axis=0)
        points.append(pts)
        radii.append(np.linspace(radius, radius * 0.6, count) * px_per_mm)
        weights.append(np.full(count, step / px_per_mm * 0.035))
        if depth < 3 and radius > 0.4:
            for side in (-1, 1):
                stack.append((pts[-1], heading + side * rng.uniform(0.3, 0.7), radius * 0.7, depth + 1))
    render_vessels(layer, np.concatenate(points), np.concatenate(radii), np.concatenate(weights))
    return layer


def build_chest(rng: np.random.Generator, size: int, spacing_mm: float, target: np.ndarray, background: str,
                heart_centre_px: np.ndarray) -> Chest:
    """The static layers, placed so that ``background`` lies under the target's mean position."""
    px_per_mm = 1.0 / spacing_mm
    coords = np.arange(size, dtype=np.float32) + 0.5
    x, y = np.meshgrid(coords, coords)
    features = {"background": background}

    # Soft tissue: obliquity gradient, body thickness and fractal texture.
    angle = rng.uniform(0, 2 * np.pi)
    gradient = ((x - size / 2) * np.cos(angle) + (y - size / 2) * np.sin(angle)) / size
    wall = 2.6 + rng.uniform(0.2, 0.6) * gradient + 0.04 * soft_noise(rng, size, 1.6, 8 * px_per_mm)
    wall += 0.025 * soft_noise(rng, size, 1.0, 1.5 * px_per_mm)
    # Overlapping soft tissue and fat: the mid-frequency mottle of every real chest radiograph.
    wall += rng.uniform(0.02, 0.045) * soft_noise(rng, size, 1.4, 2.0 * px_per_mm)

    # Lungs: air where the mediastinum is not. The lung edge runs beside the heart.
    lung_open = background == "lung"
    lung_side = np.sign(target[0] - heart_centre_px[0]) or 1.0
    edge = heart_centre_px[0] + lung_side * rng.uniform(0.15, 0.45) * size
    if lung_open:
        edge = target[0] - lung_side * rng.uniform(0.05, 0.2) * size
    lung_mask = 0.5 + 0.5 * np.tanh(lung_side * (x - edge) / (25 * px_per_mm))
    lung_depth = rng.uniform(0.35, 0.8)
    hilum = np.array([edge - lung_side * 0.1 * size, rng.uniform(0.2, 0.5) * size])
    markings = _lung_markings(rng, size, px_per_mm, hilum)
    mottle = 0.035 * soft_noise(rng, size, 1.2, 3 * px_per_mm)
    wall += lung_mask * (-lung_depth + markings + mottle)
    # A weak shadow of the other lung behind the heart, for variety.
    wall -= rng.uniform(0.0, 0.25) * (1 - lung_mask) * (0.5 + 0.5 * np.tanh((y - 0.2 * size) / (60 * px_per_mm)))
    ribs, rib_kinds = _ribs(rng, size, px_per_mm, target, background == "ribs")
    wall += ribs
    features["ribs"] = rib_kinds

    # Diaphragm dome: a spherical cap below a curved edge, thickening as the square root.
    if background == "diaphragm":
        dome_top = target[1] + rng.uniform(-8, 12) * px_per_mm
        dome_x = target[0] + rng.uniform(-0.2, 0.2) * size
    else:
        dome_top = rng.uniform(0.75, 1.25) * size
        dome_x = rng.uniform(0.1, 0.9) * size
    curvature = rng.uniform(0.6, 1.6) / size
    below = y - (dome_top + curvature * (x - dome_x) ** 2)
    radius_mm = rng.uniform(120, 200)
    diaphragm = 0.02 * np.sqrt(np.maximum(below, 0) / px_per_mm * radius_mm)
    diaphragm = np.minimum(diaphragm, rng.uniform(0.8, 1.4))
    bubble_centre = np.array([dome_x + rng.uniform(-0.3, 0.3) * size, dome_top + rng.uniform(25, 60) * px_per_mm])
    bubble = np.exp(-(((x - bubble_centre[0]) / (25 * px_per_mm)) ** 2 + ((y - bubble_centre[1]) / (15 * px_per_mm)) ** 2))
    diaphragm -= rng.uniform(0.0, 0.35) * bubble * (below > 0)
    features["dome_top_px"] = round(float(dome_top), 1)

    if background == "spine":
        spine_x = target[0] + rng.uniform(-12, 12) * px_per_mm
    else:
        spine_x = float(rng.choice([-1, 1])) * rng.uniform(0.55, 0.9) * size + size / 2
    spine = _spine(rng, size, px_per_mm, spine_x, rng.uniform(-0.12, 0.12))
    features["spine_x_px"] = round(float(spine_x), 1)

    heart_mu = rng.uniform(0.0015, 0.003) if lung_open else rng.uniform(0.003, 0.007)
    return Chest(wall.astype(np.float32), diaphragm.astype(np.float32), spine.astype(np.float32), float(heart_mu),
                 features)


def shifted(layer: np.ndarray, shift_px: np.ndarray) -> np.ndarray:
    if float(np.abs(shift_px).max()) < 1e-3:  # the spine, when the table does not move
        return layer
    matrix = np.float32([[1, 0, shift_px[0]], [0, 1, shift_px[1]]])
    return cv2.warpAffine(layer, matrix, (layer.shape[1], layer.shape[0]), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REFLECT)
