"""Small sequences with known tip positions, made in memory for tracker tests."""

from __future__ import annotations

import numpy as np

from annotations.boxes import Box

BOX_SIZE = 12.0


def blob_sequence(frames: int = 40, size: int = 128, start=(40.0, 50.0), step=(1.5, 0.8),
                  vanish_from: int | None = None, seed: int = 0) -> tuple[np.ndarray, list[Box]]:
    """A bright blob (about 12 px across) moving ``step`` px per frame on a noisy background.

    From ``vanish_from`` on the blob is gone; the boxes keep following its would-be path.
    """
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:size, 0:size] + 0.5  # pixel centres
    images, boxes = [], []
    for index in range(frames):
        cx, cy = start[0] + step[0] * index, start[1] + step[1] * index
        image = 60.0 + rng.normal(0.0, 8.0, (size, size))
        if vanish_from is None or index < vanish_from:
            image += 140.0 * np.exp(-((cols - cx) ** 2 + (rows - cy) ** 2) / (2 * 3.0**2))
        images.append(np.clip(image, 0, 255).astype(np.uint8))
        boxes.append(Box.from_center(cx, cy, BOX_SIZE))
    return np.stack(images), boxes


def track(tracker, frames: np.ndarray, first_box: Box) -> tuple[list[Box], list[float]]:
    tracker.init(frames[0], first_box)
    boxes, confidences = [], []
    for frame in frames[1:]:
        box, confidence = tracker.update(frame)
        boxes.append(box)
        confidences.append(confidence)
    return boxes, confidences


def center_errors(boxes: list[Box], truth: list[Box]) -> np.ndarray:
    return np.array([box.center_distance(expected) for box, expected in zip(boxes, truth)])
