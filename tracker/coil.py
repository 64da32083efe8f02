"""The guidewire's radiopaque coil as a dark ridge, and a walk along it to its distal end.

The network often takes the coil's proximal end, or a point along the coil, for the tip:
locally the two ends of the coil look alike. Globally they do not: the tip is the end the
coil runs *away from* in the direction the tip pointed a frame ago. So, after each
accepted peak, the tracker walks along the coil from the peak in the distal direction
(opposite to the remembered tip-to-coil direction) and, when the walk goes a long way,
proposes the walk's end as the tip. Three checks keep the walk off look-alike ridges
(a contrast-filled vessel that continues beyond the tip, a crossing branch):

- the coil is measured once at ``init`` from the confirmed box: its direction, its
  darkness against its sides (``strength``) and its length; a run whose coil cannot be
  told from what lies beyond the tip (a vessel around the tip as dark as the coil, a
  ridge longer than ``max_length_px``) turns the walk off;
- the ridge walked must be nearly as dark as the coil;
- distal walk plus the proximal walk from the same point must add up to the coil's
  length: from the coil's proximal end or from a point along the coil they do, from the
  true tip along a vessel beyond it they do not.

The runtime (``tracker/runtime.py``) then looks at the proposed end with the network before
it moves the track there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

_ALL_HEADINGS = np.deg2rad(np.arange(0.0, 360.0, 5.0))
_TURNS = np.deg2rad(np.arange(-30.0, 31.0, 10.0))  # how far the walk may turn in one step
_FOLLOW = np.deg2rad(np.arange(-60.0, 61.0, 10.0))  # how far the coil may turn between frames
_DIRECTION_SPAN = np.arange(2.0, 10.0, 1.0)  # px along a heading that decide the coil's direction
_STEP_SPAN = (1.0, 2.0, 3.0, 4.0)  # px ahead that one step of the walk looks at


@dataclass(frozen=True)
class CoilShape:
    """What ``measure`` found of the coil at the confirmed tip."""

    direction: tuple[float, float]  # unit vector from the tip back along the coil
    strength: float  # grey levels the coil is darker than its sides
    length_px: float  # walked from the tip to where the coil's darkness ends
    usable: bool  # False: the walk would not tell the tip from what lies around it


@dataclass(frozen=True)
class Walk:
    end: tuple[float, float]
    length_px: float
    strengths: tuple[float, ...]  # the ridge's darkness at each step

    @property
    def mean_strength(self) -> float:
        return float(np.mean(self.strengths)) if self.strengths else 0.0


class CoilImage:
    """One frame, smoothed, with ridge measurements along headings.

    Given ``around``, only a window around that point (``window_px`` either side, 48 px unless
    told) is smoothed at first (most frames walk a step or two); a measurement that reaches
    beyond it smooths the whole frame, so the values are the whole frame's either way (up to the
    blur's last-digit rounding)."""

    _WINDOW_PX = 48  # half-width of the first window
    _MARGIN_PX = 8  # the blur's kernel reach plus the bilinear neighbour

    def __init__(self, frame: np.ndarray, around: tuple[float, float] | None = None, side_px: float = 3.5,
                 blur_px: float = 1.2, step_px: float = 2.0, window_px: int | None = None) -> None:
        self.frame = frame
        self.blur_px = blur_px
        self.side_px = side_px  # the coil is ~2 px wide: its sides at 3.5 px are background
        self.step_px = step_px
        height, width = frame.shape
        if around is None:
            self._smooth(0, 0, width, height)
        else:
            x, y = int(round(around[0])), int(round(around[1]))
            half = window_px or self._WINDOW_PX
            self._smooth(min(max(x - half, 0), width), min(max(y - half, 0), height),
                         min(max(x + half, 0), width), min(max(y + half, 0), height))

    def _smooth(self, x0: int, y0: int, x1: int, y1: int) -> None:
        height, width = self.frame.shape
        if x1 - x0 < 2 * self._MARGIN_PX or y1 - y0 < 2 * self._MARGIN_PX:
            x0, y0, x1, y1 = 0, 0, width, height
        self.origin = np.array([x0, y0], np.float32)
        self.image = cv2.GaussianBlur(self.frame[y0:y1, x0:x1].astype(np.float32), (0, 0), self.blur_px)
        margin = self._MARGIN_PX
        # Where the window meets the frame's edge, points beyond it are clamped as the whole frame's are.
        self._safe = (-np.inf if x0 == 0 else x0 + margin, -np.inf if y0 == 0 else y0 + margin,
                      np.inf if x1 == width else x1 - margin, np.inf if y1 == height else y1 - margin)

    def ridge(self, point, headings, span=_STEP_SPAN) -> np.ndarray:
        """Per heading (K, 2): how much darker the segment ``span`` px ahead of ``point`` is
        than the two parallel segments ``side_px`` to either side (grey levels)."""
        headings = np.atleast_2d(np.asarray(headings, np.float32))
        normals = np.stack([-headings[:, 1], headings[:, 0]], axis=1)
        along = np.asarray(span, np.float32)[None, :, None]
        centre = np.asarray(point, np.float32)[None, None] + along * headings[:, None]
        sides = self.side_px * normals[:, None]
        samples = np.concatenate([centre, centre + sides, centre - sides], axis=1)
        count, length = centre.shape[:2]
        grey = self._sample(samples.reshape(-1, 2)).reshape(count, 3 * length)
        background = 0.5 * (grey[:, length:2 * length] + grey[:, 2 * length:])
        return (background - grey[:, :length]).mean(axis=1)

    def direction(self, point, around: tuple[float, float] | None = None) -> tuple[np.ndarray, float]:
        """The heading from ``point`` along which the ridge is darkest (within 60 degrees of
        ``around`` when given) and that darkness."""
        if around is None:
            angles = _ALL_HEADINGS
        else:
            angles = math.atan2(around[1], around[0]) + _FOLLOW
        headings = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        strengths = self.ridge(point, headings, _DIRECTION_SPAN)
        best = int(np.argmax(strengths))
        return headings[best], float(strengths[best])

    def walk(self, point, heading, threshold: float, max_steps: int) -> Walk:
        """Follow the ridge from ``point``, turning at most 30 degrees a step, while it stays
        darker than ``threshold``."""
        position = np.asarray(point, np.float32)
        heading = np.asarray(heading, np.float32)
        strengths = []
        for _ in range(max_steps):
            angles = math.atan2(float(heading[1]), float(heading[0])) + _TURNS
            headings = np.stack([np.cos(angles), np.sin(angles)], axis=1).astype(np.float32)
            ahead = self.ridge(position, headings)
            best = int(np.argmax(ahead))
            if ahead[best] < threshold:
                break
            strengths.append(float(ahead[best]))
            heading = headings[best]
            position = position + self.step_px * heading
        return Walk((float(position[0]), float(position[1])), self.step_px * len(strengths), tuple(strengths))

    def _sample(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, np.float32).reshape(-1, 2)
        left, top, right, bottom = self._safe
        if (points[:, 0].min() < left or points[:, 1].min() < top
                or points[:, 0].max() > right or points[:, 1].max() > bottom):
            height, width = self.frame.shape
            self._smooth(0, 0, width, height)
        local = np.ascontiguousarray(points - self.origin, np.float32).reshape(1, -1, 2)
        return cv2.remap(self.image, local[..., 0], local[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)[0]


@dataclass(frozen=True)
class CoilWalkPolicy:
    threshold_share: float = 0.45  # of the coil's strength: darker than this is still coil
    # (the wire's shaft beyond the coil is about 40 % as dense and half as wide)
    ambiguous_share: float = 0.6  # the ridge beyond the tip this dark, relative to the coil's:
    # the walk cannot tell them apart, so it is off for the run
    path_share: float = 0.75  # a walk along a ridge less dark than this share of the coil is not the coil.
    # 0.6 before stop 23: a vessel or the catheter lying over the tip is a band 60-75 % as dark as the
    # coil that can run the coil's length from the tip, and the walk took right tracks off the tip along
    # it (the worst run of 70000-70999, 70775: 87 of 89 frames failed). At 0.75, 1000 fresh runs
    # (80000-80999) failed 2171 frames against 2365, 13 runs better and 5 worse; the 960 seen runs
    # 1705 against 1684 (9 and 9: walks from the coil's proximal end that were that faint are refused
    # too); a second fresh set decided (90000-90799: 1878 against 1999, 10 better and 4 worse;
    # tracker/weights/HISTORY.md)
    min_walk_px: float = 8.0  # shorter walks leave the network's peak alone
    length_tolerance: float = 0.25  # share of the coil's length the two walks may miss it by
    min_length_tolerance_px: float = 8.0
    max_length_px: float = 160.0  # the coil is 30-120 px at 512 px; a ridge longer than this
    # from the tip is not the coil alone


def _steps(image: CoilImage, policy: CoilWalkPolicy) -> int:
    """The most steps a walk may take: the longest ridge that can still be the coil alone."""
    return int(policy.max_length_px / image.step_px)


def measure(image: CoilImage, tip: tuple[float, float], policy: CoilWalkPolicy) -> CoilShape:
    """The coil at a confirmed tip: its direction, darkness and length, and whether a walk
    along it can be trusted in this run."""
    direction, strength = image.direction(tip)
    beyond = float(image.ridge(tip, -direction, _DIRECTION_SPAN)[0])
    # The darkness along the first 24 px of the coil: steadier than one heading's.
    first = image.walk(tip, direction, 0.3 * strength, max_steps=12)
    coil_strength = float(np.median(first.strengths)) if first.strengths else strength
    whole = image.walk(tip, direction, policy.threshold_share * coil_strength, max_steps=_steps(image, policy))
    usable = (strength > 0 and beyond < policy.ambiguous_share * strength
              and 5 * image.step_px <= whole.length_px < policy.max_length_px)
    return CoilShape((float(direction[0]), float(direction[1])), coil_strength, whole.length_px, usable)


def distal_end(image: CoilImage, point: tuple[float, float], coil: CoilShape,
               policy: CoilWalkPolicy) -> tuple[float, float] | None:
    """Where the coil ends distally of ``point`` when ``point`` lies on the coil's proximal
    end or along the coil; ``None`` when it does not, or when the walk cannot be trusted."""
    threshold = policy.threshold_share * coil.strength
    direction = np.asarray(coil.direction, np.float32)
    steps = _steps(image, policy)
    distal = image.walk(point, -direction, threshold, max_steps=steps)
    if distal.length_px < policy.min_walk_px or distal.mean_strength < policy.path_share * coil.strength:
        return None
    proximal = image.walk(point, direction, threshold, max_steps=steps)
    if abs(distal.length_px + proximal.length_px - coil.length_px) > length_tolerance(coil, policy):
        return None
    return distal.end


def follow(image: CoilImage, tip: tuple[float, float], coil: CoilShape, policy: CoilWalkPolicy) -> CoilShape:
    """The coil's direction at this frame's tip, for the next frame's walk (kept when the
    ridge there is too faint to tell)."""
    heading, strength = image.direction(tip, around=coil.direction)
    if strength < policy.threshold_share * coil.strength:
        return coil
    return replace(coil, direction=(float(heading[0]), float(heading[1])))


def length_tolerance(coil: CoilShape, policy: CoilWalkPolicy) -> float:
    """How far a walk's length may miss the coil's and still be taken for the coil."""
    return max(policy.length_tolerance * coil.length_px, policy.min_length_tolerance_px)


def proximal_end(image: CoilImage, tip: tuple[float, float], coil: CoilShape,
                 policy: CoilWalkPolicy) -> tuple[float, float] | None:
    """Where the coil that ends distally at ``tip`` ends proximally: the walk along the coil's
    direction, when it runs about the coil's length; ``None`` when it does not."""
    tolerance = length_tolerance(coil, policy)
    along = image.walk(tip, np.asarray(coil.direction, np.float32), policy.threshold_share * coil.strength,
                       max_steps=int((coil.length_px + tolerance) / image.step_px))
    return along.end if abs(along.length_px - coil.length_px) <= tolerance else None


def other_end(image: CoilImage, point: tuple[float, float], toward: tuple[float, float], coil: CoilShape,
              policy: CoilWalkPolicy) -> tuple[float, float] | None:
    """The coil's other end, walked from ``point`` along the coil heading for ``toward``, when
    ``point`` is the proximal end of a coil whose tip lies nearer ``toward``: the coil runs its
    length from ``point`` that way, ends nearer ``toward`` by half a coil or more, and ends there
    as a wire's tip does (no darker straight beyond it than the wire's shaft beyond ``point``).
    ``None`` otherwise. The runtime asks this of a lost tip found again at a coil's end: the
    two ends look alike to the network, and a tip hidden for a few frames has no heading to walk
    by, only the position it was held at (``toward``)."""
    distance = math.hypot(toward[0] - point[0], toward[1] - point[1])
    if distance < 0.5 * coil.length_px:
        return None
    heading, strength = image.direction(point, around=((toward[0] - point[0]) / distance,
                                                       (toward[1] - point[1]) / distance))
    if strength < policy.path_share * coil.strength:
        return None
    along = image.walk(point, heading, policy.threshold_share * coil.strength,
                       max_steps=int(coil.length_px / image.step_px))
    too_short = along.length_px < coil.length_px - length_tolerance(coil, policy)
    if too_short or along.mean_strength < policy.path_share * coil.strength:
        return None
    end = along.end
    if math.hypot(end[0] - toward[0], end[1] - toward[1]) > distance - 0.5 * coil.length_px:
        return None
    if _beyond(image, end, point) > _beyond(image, point, end):
        return None
    return end


def _beyond(image: CoilImage, end: tuple[float, float], other: tuple[float, float]) -> float:
    """How dark the ridge straight beyond the coil's ``end`` is (the coil runs from ``end``
    toward ``other``): the shaft continues beyond the proximal end, nothing beyond the tip."""
    vector = (other[0] - end[0], other[1] - end[1])
    norm = math.hypot(*vector) or 1.0
    heading, _ = image.direction(end, around=(vector[0] / norm, vector[1] / norm))
    return float(image.ridge(end, -heading, _DIRECTION_SPAN)[0])
