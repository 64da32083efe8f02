"""OpenCV's CSRT, KCF and MIL trackers (contrib modules) under the common interface.

Two adaptations for guidewire tips:

- **Working box.** A tip box is about 12 px: too few pixels for the correlation
  filters' features (HOG cells of 4 px, a 25 px MIL search radius around a patch of
  that size) and too small a search area for tips that move up to 22 px per frame.
  Each tracker is therefore initialised on a *working box* with the same centre and
  at least ``working_box_min`` px a side (32, 48 for KCF whose search area is only
  2.5 times its box; twice the tip box when that is larger), and
  the reported box is the tip's own size centred on the working box's centre.
- **Confidence.** None of the three exposes a score in Python; ``update`` returns
  only a success flag. The confidence is 0 when the tracker reports failure, else
  the NCC score (clipped to [0, 1]) between the tip's first-frame template and the
  patch at the reported box, so that it falls when the tip is hidden.

Frames are given to OpenCV as 3-channel uint8 images and boxes as integer rects,
as these trackers require.

MIL draws its random Haar features with the C library's ``rand()`` (OpenCV's
``CvHaarEvaluator::FeatureHaar``), whose state belongs to the whole process and which
``cv2.setRNGSeed`` does not reach: unseeded, a MIL run's answer depends on how many calls to
``rand()`` anything in the process made before it (earlier MIL runs, onnxruntime). Each
``MILTracker.init`` therefore seeds ``rand()`` with its ``seed``, so that a run repeats.
"""

from __future__ import annotations

import ctypes
import math

import cv2
import numpy as np

from annotations.boxes import Box
from tracker.base import Tracker
from tracker.baselines.ncc import TemplateMatcher, confidence_from_score

WORKING_BOX_MIN = 32


def _c_srand():
    """The C library's ``srand``, as the process's OpenCV sees it, or None where it cannot be found."""
    try:
        return ctypes.CDLL(None).srand
    except (OSError, AttributeError, TypeError):  # no dlopen(NULL) on Windows
        return None


_SRAND = _c_srand()


def _bgr(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return cv2.cvtColor(np.ascontiguousarray(frame, dtype=np.uint8), cv2.COLOR_GRAY2BGR)
    return np.ascontiguousarray(frame, dtype=np.uint8)


def _contrib_factory(name: str):
    """``cv2.TrackerX_create`` where present, else ``cv2.legacy.TrackerX_create``."""
    factory = getattr(cv2, f"Tracker{name}_create", None)
    if factory is None and hasattr(cv2, "legacy"):
        factory = getattr(cv2.legacy, f"Tracker{name}_create", None)
    if factory is None:
        raise RuntimeError(f"OpenCV {cv2.__version__} has no {name} tracker: install opencv-contrib-python-headless")
    return factory


class OpenCVTracker(Tracker):
    opencv_name = ""
    # OpenCV's KCF does not detect on its first update after init, only learns there:
    # it learns the tip displaced by the first frame's motion and then reports every
    # box offset by that motion. One update on the init frame itself avoids this.
    prime_on_first_frame = False

    working_box_min = WORKING_BOX_MIN

    def __init__(self, working_box_min: int | None = None, weights: str | None = None, device: str = "cpu"):
        if working_box_min is not None:
            self.working_box_min = working_box_min
        self._tracker = None
        self._size: tuple[float, float] = (0.0, 0.0)
        self._box: Box | None = None
        self._matcher: TemplateMatcher | None = None

    def _working_rect(self, box: Box, frame_shape: tuple[int, ...]) -> tuple[int, int, int, int]:
        side = max(self.working_box_min, 2 * int(math.ceil(max(box.width, box.height))))
        height, width = frame_shape[:2]
        side = min(side, width, height)
        cx, cy = box.center
        left = int(np.clip(round(cx - side / 2), 0, width - side))
        top = int(np.clip(round(cy - side / 2), 0, height - side))
        return (left, top, side, side)

    def init(self, frame: np.ndarray, box: Box) -> None:
        self._tracker = _contrib_factory(self.opencv_name)()
        self._tracker.init(_bgr(frame), self._working_rect(box, frame.shape))
        if self.prime_on_first_frame:
            self._tracker.update(_bgr(frame))
        self._size = (box.width, box.height)
        self._box = box
        self._matcher = TemplateMatcher(frame, box, context=0)
        # The working rect is integer and may be shifted at the image border: keep
        # the tip's offset from its centre so the first update does not jump.
        left, top, side, _ = self._working_rect(box, frame.shape)
        self._offset = (box.center[0] - (left + side / 2), box.center[1] - (top + side / 2))

    def update(self, frame: np.ndarray) -> tuple[Box, float]:
        if self._tracker is None or self._box is None:
            raise RuntimeError("init() must be called before update()")
        ok, rect = self._tracker.update(_bgr(frame))
        if not ok:
            return self._box, 0.0
        left, top, width, height = (float(v) for v in rect)
        center = (left + width / 2 + self._offset[0], top + height / 2 + self._offset[1])
        self._box = Box.from_center(*center, *self._size)
        match = self._matcher.match(frame, center, radius=1)
        return self._box, confidence_from_score(float(match.score_at(*center)))


class CSRTTracker(OpenCVTracker):
    name = "csrt"
    opencv_name = "CSRT"


class KCFTracker(OpenCVTracker):
    name = "kcf"
    opencv_name = "KCF"
    prime_on_first_frame = True
    # KCF searches only its padded window (2.5 x the box): 32 px loses fast tips.
    working_box_min = 48


class MILTracker(OpenCVTracker):
    name = "mil"
    opencv_name = "MIL"

    def __init__(self, working_box_min: int | None = None, weights: str | None = None, device: str = "cpu",
                 seed: int = 1):
        super().__init__(working_box_min, weights, device)
        self.seed = seed  # 1, the C library's own initial seed: a process's first MIL run is as it was unseeded

    def init(self, frame: np.ndarray, box: Box) -> None:
        if _SRAND is not None:
            _SRAND(ctypes.c_uint(self.seed))  # the Haar features are drawn when OpenCV's tracker is initialised
        super().init(frame, box)
