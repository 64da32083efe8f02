"""Normalised cross-correlation template matching: the oldest tip tracker there is.

The template is the target's box plus a few pixels of context, cut out of the first
frame at sub-pixel precision. Each frame is searched in a window around a predicted
centre (the last position for plain NCC, a filter's prediction for the fused
trackers) with ``cv2.matchTemplate(TM_CCOEFF_NORMED)``; the peak is refined to
sub-pixel by a parabola through its neighbours, and the peak score is the confidence.

Tips move about 9 px per frame on average with the heartbeat and up to about 22 px,
so the default search radius (32 px) covers the fastest moves with a margin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from annotations.boxes import Box
from tracker.base import Tracker

DEFAULT_SEARCH_RADIUS = 32
DEFAULT_CONTEXT = 2


def crop(frame: np.ndarray, left: int, top: int, width: int, height: int) -> np.ndarray:
    """An integer-aligned patch; parts outside the frame repeat its border."""
    center = (left + (width - 1) / 2.0, top + (height - 1) / 2.0)
    return cv2.getRectSubPix(frame, (width, height), center)


def _parabola_offset(left: float, middle: float, right: float) -> float:
    """Where a parabola through three equally spaced samples peaks, relative to the middle."""
    curvature = left - 2.0 * middle + right
    if curvature >= 0.0:  # not a maximum (flat or a valley): keep the integer peak
        return 0.0
    return float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))


@dataclass(frozen=True)
class Match:
    """The best match in one search window, and the window's whole score map."""

    center: tuple[float, float]  # refined centre of the target, box coordinates
    score: float  # peak TM_CCOEFF_NORMED score in [-1, 1]
    scores: np.ndarray  # (2R+1, 2R+1) float32 scores; scores[j, i] is centre first_center + (i, j)
    first_center: tuple[float, float]  # the centre that scores[0, 0] stands for

    def score_at(self, x: float, y: float) -> np.ndarray:
        """Bilinear score at centres (x, y) (arrays); -1 outside the window."""
        x = np.asarray(x, dtype=np.float64) - self.first_center[0]
        y = np.asarray(y, dtype=np.float64) - self.first_center[1]
        rows, cols = self.scores.shape
        inside = (x >= 0) & (y >= 0) & (x <= cols - 1) & (y <= rows - 1)
        xc, yc = np.clip(x, 0, cols - 1), np.clip(y, 0, rows - 1)
        x0 = np.minimum(np.floor(xc).astype(int), cols - 2)
        y0 = np.minimum(np.floor(yc).astype(int), rows - 2)
        fx, fy = xc - x0, yc - y0
        s = self.scores
        value = (
            s[y0, x0] * (1 - fx) * (1 - fy)
            + s[y0, x0 + 1] * fx * (1 - fy)
            + s[y0 + 1, x0] * (1 - fx) * fy
            + s[y0 + 1, x0 + 1] * fx * fy
        )
        return np.where(inside, value, -1.0)


class TemplateMatcher:
    """A fixed template of the target and a matcher around any predicted centre."""

    def __init__(self, frame: np.ndarray, box: Box, context: int = DEFAULT_CONTEXT):
        self.half = int(math.ceil(max(box.width, box.height) / 2.0)) + context
        size = 2 * self.half + 1
        cx, cy = box.center
        # getRectSubPix works in pixel-index coordinates (pixel centres on integers).
        self.template = cv2.getRectSubPix(_gray(frame), (size, size), (cx - 0.5, cy - 0.5))

    @property
    def size(self) -> int:
        return self.template.shape[0]

    def match(self, frame: np.ndarray, center: tuple[float, float], radius: int) -> Match:
        """Search a (2*radius+1)^2 grid of centres around ``center``."""
        frame = _gray(frame)
        # Integer index of the pixel holding the predicted centre.
        col, row = int(math.floor(center[0])), int(math.floor(center[1]))
        window = self.size + 2 * radius
        patch = crop(frame, col - self.half - radius, row - self.half - radius, window, window)
        scores = cv2.matchTemplate(patch, self.template, cv2.TM_CCOEFF_NORMED)
        # A flat patch (uniform frame, replicated border) gives NaN or inf: no evidence.
        scores = np.nan_to_num(scores, nan=-1.0, posinf=-1.0, neginf=-1.0)
        j, i = np.unravel_index(int(np.argmax(scores)), scores.shape)
        peak = float(scores[j, i])
        dx = _parabola_offset(scores[j, i - 1], peak, scores[j, i + 1]) if 0 < i < scores.shape[1] - 1 else 0.0
        dy = _parabola_offset(scores[j - 1, i], peak, scores[j + 1, i]) if 0 < j < scores.shape[0] - 1 else 0.0
        first = (col - radius + 0.5, row - radius + 0.5)
        return Match(center=(first[0] + i + dx, first[1] + j + dy), score=peak, scores=scores, first_center=first)


def confidence_from_score(score: float) -> float:
    """TM_CCOEFF_NORMED lies in [-1, 1]; anti-correlation is no evidence at all."""
    return float(np.clip(score, 0.0, 1.0))


def _gray(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    return np.ascontiguousarray(frame, dtype=np.uint8)


class NCCTracker(Tracker):
    """Template matching around the last position, no motion model."""

    name = "ncc"

    def __init__(self, search_radius: int = DEFAULT_SEARCH_RADIUS, context: int = DEFAULT_CONTEXT,
                 weights: str | None = None, device: str = "cpu"):
        self.search_radius = search_radius
        self.context = context
        self._matcher: TemplateMatcher | None = None
        self._box: Box | None = None

    def init(self, frame: np.ndarray, box: Box) -> None:
        self._matcher = TemplateMatcher(frame, box, self.context)
        self._box = box

    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        if self._matcher is None or self._box is None:
            raise RuntimeError("init() must be called before update()")
        match = self._matcher.match(frame, self._box.center, self.search_radius)
        self._box = Box.from_center(*match.center, self._box.width, self._box.height)
        return self._box, confidence_from_score(match.score)
