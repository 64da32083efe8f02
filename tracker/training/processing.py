"""Crops and label assignment.

A crop is an affine warp of the frame centred on a point (sub-pixel), optionally rotated
and scaled; ``crop_transform`` is the one place that maps frame coordinates to crop
coordinates, used by training and by the runtime tracker alike. Borders replicate the
edge pixels, at training and at run time.

Labels live on the response grid (stride 4 for the default model: a 12 px tip spans three
cells): a cell is positive when its grid point lies within ``positive_radius`` cells of the
target centre (about 12 positive cells for radius 2), centerness is a Gaussian of that
distance, the offset is the centre's position relative to the grid point in cells, and
the size is the log of width and height over the heads' reference size.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from tracker.models.heads import SIZE_REFERENCE


def crop_transform(center: tuple[float, float], size: int, angle_deg: float = 0.0, scale: float = 1.0) -> np.ndarray:
    """2x3 matrix A, b with crop = A (frame - center) + size / 2, in box coordinates
    (pixel corners; the centre of pixel (c, r) is (c + 0.5, r + 0.5))."""
    angle = math.radians(angle_deg)
    cos, sin = math.cos(angle) * scale, math.sin(angle) * scale
    linear = np.array([[cos, -sin], [sin, cos]], dtype=np.float64)
    offset = size / 2.0 - linear @ np.asarray(center, dtype=np.float64)
    return np.hstack([linear, offset[:, None]])


def apply_transform(matrix: np.ndarray, x: float, y: float) -> tuple[float, float]:
    u = matrix[0, 0] * x + matrix[0, 1] * y + matrix[0, 2]
    v = matrix[1, 0] * x + matrix[1, 1] * y + matrix[1, 2]
    return float(u), float(v)


def warp_crop(frame: np.ndarray, matrix: np.ndarray, size: int) -> np.ndarray:
    """The crop as float32 (size, size); cv2 works in pixel-index coordinates, hence the 0.5s."""
    linear = matrix[:, :2]
    index_offset = matrix[:, 2] + linear @ np.array([0.5, 0.5]) - 0.5
    index_matrix = np.hstack([linear, index_offset[:, None]]).astype(np.float64)
    if np.allclose(linear, np.eye(2)) and np.allclose(index_offset, np.round(index_offset)):
        return _integer_crop(frame, int(round(-index_offset[0])), int(round(-index_offset[1])), size)
    return cv2.warpAffine(frame, index_matrix, (size, size), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE).astype(np.float32)


def _integer_crop(frame: np.ndarray, left: int, top: int, size: int) -> np.ndarray:
    """A plain slice (fast path at run time), edge-replicated where it leaves the frame."""
    height, width = frame.shape
    if left >= 0 and top >= 0 and left + size <= width and top + size <= height:
        return frame[top:top + size, left:left + size].astype(np.float32)
    rows = np.clip(np.arange(top, top + size), 0, height - 1)
    cols = np.clip(np.arange(left, left + size), 0, width - 1)
    return frame[rows[:, None], cols[None, :]].astype(np.float32)


def assign_labels(center: tuple[float, float] | None, box_size: tuple[float, float], grid: int, stride: int,
                  positive_radius: float) -> dict[str, np.ndarray]:
    """Targets on a (grid, grid) response map; ``center`` None for a pair without the target."""
    cls = np.zeros((grid, grid), np.float32)
    ctr = np.zeros((grid, grid), np.float32)
    offset = np.zeros((2, grid, grid), np.float32)
    size = np.zeros((2, grid, grid), np.float32)
    if center is not None:
        points = np.arange(grid, dtype=np.float32) * stride
        dx = (center[0] - points[None, :]) / stride
        dy = (center[1] - points[:, None]) / stride
        distance = np.sqrt(dx ** 2 + dy ** 2)
        positive = distance <= positive_radius
        cls[positive] = 1.0
        ctr[:] = np.exp(-0.5 * distance ** 2)
        offset[0], offset[1] = dx, dy
        size[0] = math.log(max(box_size[0], 1.0) / SIZE_REFERENCE)
        size[1] = math.log(max(box_size[1], 1.0) / SIZE_REFERENCE)
    return {"cls": cls, "ctr": ctr, "offset": offset, "size": size}
