"""Agreement statistics of two annotators, per case and over a whole workspace.

Measured on the frames where both annotators drew a box (the *pairs*):

* centre distance (mean, median, 95th percentile), in px and, where the pixel spacing
  is known, in mm (overall mm figures pool only the calibrated cases);
* IoU (quartiles, min, max and a histogram with ten bins over [0, 1]);
* Krippendorff's alpha (interval) on the tip position: the box centre's x and y, each
  frame a unit, each annotator a coder (frames with one reading count as missing data);

and on all frames:

* each annotator's systematic offset: mean (dx, dy) of their box centre minus the
  frame's trusted final label (consensus or adjudicated box) where both exist. Against
  the plain consensus mean(A, B) the two offsets would just be mirror images;
* confirmation rate: frames confirmed (with a box or as absent) by the protocol alone,
  over all frames; and the counts of every protocol and review state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from annotations.protocol import CONFIRMED, CONFIRMED_ABSENT, PROTOCOL_STATES, REVIEW_STATES
from annotations.reconciled import TRUSTED_STATES

IOU_BINS = np.linspace(0.0, 1.0, 11)


@dataclass(frozen=True)
class CaseData:
    """What the statistics need of one case (from the store's FrameStates)."""

    name: str
    pixel_spacing_mm: float | None
    frames: tuple  # FrameState-like: frame, a, b, box, status, protocol_status

    @classmethod
    def from_store(cls, workspace, case: str) -> "CaseData":
        info = workspace.case(case)
        return cls(info.name, info.pixel_spacing_mm, tuple(workspace.frame_states(case)))


def _summary(values: Sequence[float]) -> dict | None:
    if len(values) == 0:
        return None
    array = np.asarray(values, dtype=float)
    return {
        "mean": round(float(array.mean()), 4),
        "median": round(float(np.median(array)), 4),
        "p95": round(float(np.percentile(array, 95)), 4),
        "max": round(float(array.max()), 4),
        "n": int(array.size),
    }


def _iou_summary(values: Sequence[float]) -> dict | None:
    if len(values) == 0:
        return None
    array = np.asarray(values, dtype=float)
    counts, _ = np.histogram(array, bins=IOU_BINS)
    q1, median, q3 = np.percentile(array, [25, 50, 75])
    return {
        "q1": round(float(q1), 4),
        "median": round(float(median), 4),
        "q3": round(float(q3), 4),
        "min": round(float(array.min()), 4),
        "max": round(float(array.max()), 4),
        "mean": round(float(array.mean()), 4),
        "n": int(array.size),
        "histogram": {"bins": [round(float(b), 2) for b in IOU_BINS], "counts": [int(c) for c in counts]},
    }


def krippendorff_interval(values_a: Sequence[float], values_b: Sequence[float]) -> float | None:
    """Alpha (interval) for two coders; NaN entries are missing. None when it is undefined."""
    import krippendorff

    data = np.array([values_a, values_b], dtype=float)
    pairable = np.sum(~np.isnan(data).any(axis=0))
    if pairable < 2:
        return None
    present = data[~np.isnan(data)]
    if np.allclose(present, present[0]):
        return None  # no variation at all: alpha is 0/0
    alpha = krippendorff.alpha(reliability_data=data, level_of_measurement="interval")
    return None if not math.isfinite(alpha) else round(float(alpha), 5)


@dataclass
class _Pooled:
    """Per-frame measurements, pooled over the cases they come from."""

    distances_px: list
    distances_mm: list
    ious: list
    offsets: dict
    tip_a: list
    tip_b: list
    statuses: list
    protocol_statuses: list
    calibrated_cases: int = 0

    @classmethod
    def empty(cls) -> "_Pooled":
        return cls([], [], [], {"annotator_a": [], "annotator_b": []}, [], [], [], [])

    def add(self, case: CaseData) -> None:
        if case.pixel_spacing_mm:
            self.calibrated_cases += 1
        for state in case.frames:
            self.statuses.append(state.status)
            self.protocol_statuses.append(state.protocol_status)
            a, b = state.a, state.b
            self.tip_a.append(a.center if a is not None else (math.nan, math.nan))
            self.tip_b.append(b.center if b is not None else (math.nan, math.nan))
            if a is not None and b is not None:
                distance = a.center_distance(b)
                self.distances_px.append(distance)
                if case.pixel_spacing_mm:
                    self.distances_mm.append(distance * case.pixel_spacing_mm)
                self.ious.append(a.iou(b))
            final = state.box if state.status in TRUSTED_STATES else None
            if final is None:
                continue
            fx, fy = final.center
            for name, box in (("annotator_a", a), ("annotator_b", b)):
                if box is not None:
                    self.offsets[name].append((box.center[0] - fx, box.center[1] - fy))

    def result(self) -> dict:
        frames = len(self.statuses)
        tips_a = np.array(self.tip_a, dtype=float).reshape(-1, 2)
        tips_b = np.array(self.tip_b, dtype=float).reshape(-1, 2)
        counts = {state: 0 for state in PROTOCOL_STATES + REVIEW_STATES}
        for status in self.statuses:
            counts[status] = counts.get(status, 0) + 1
        protocol_counts = {state: 0 for state in PROTOCOL_STATES}
        for status in self.protocol_statuses:
            protocol_counts[status] += 1
        confirmed = protocol_counts[CONFIRMED] + protocol_counts[CONFIRMED_ABSENT]
        offsets = {}
        for name, values in self.offsets.items():
            if values:
                array = np.array(values, dtype=float)
                offsets[name] = {"dx": round(float(array[:, 0].mean()), 4), "dy": round(float(array[:, 1].mean()), 4),
                                 "n": int(len(array))}
            else:
                offsets[name] = {"dx": None, "dy": None, "n": 0}
        return {
            "frames": frames,
            "pairs": len(self.distances_px),
            "center_distance_px": _summary(self.distances_px),
            "center_distance_mm": _summary(self.distances_mm),
            "iou": _iou_summary(self.ious),
            "offset_vs_final": offsets,
            "confirmation_rate": round(confirmed / frames, 4) if frames else None,
            "protocol_states": protocol_counts,
            "states": counts,
            "trusted_frames": sum(1 for status in self.statuses if status in TRUSTED_STATES),
            "krippendorff_alpha": {
                "x": krippendorff_interval(tips_a[:, 0], tips_b[:, 0]) if frames else None,
                "y": krippendorff_interval(tips_a[:, 1], tips_b[:, 1]) if frames else None,
            },
        }


def case_statistics(case: CaseData) -> dict:
    pooled = _Pooled.empty()
    pooled.add(case)
    return {"case": case.name, "pixel_spacing_mm": case.pixel_spacing_mm, **pooled.result()}


def overall_statistics(cases: Iterable[CaseData]) -> dict:
    pooled = _Pooled.empty()
    names = []
    for case in cases:
        pooled.add(case)
        names.append(case.name)
    return {"cases": len(names), "calibrated_cases": pooled.calibrated_cases, **pooled.result()}


def frame_series(case: CaseData) -> dict:
    """Frame-wise centre distance (px), IoU and B-minus-A offset, NaN where not both drew."""
    frames, distances, ious, dx, dy = [], [], [], [], []
    for state in case.frames:
        frames.append(state.frame)
        a, b = state.a, state.b
        if a is not None and b is not None:
            distances.append(a.center_distance(b))
            ious.append(a.iou(b))
            dx.append(b.center[0] - a.center[0])
            dy.append(b.center[1] - a.center[1])
        else:
            distances.append(math.nan)
            ious.append(math.nan)
            dx.append(math.nan)
            dy.append(math.nan)
    return {"frame": frames, "center_distance_px": distances, "iou": ious, "dx": dx, "dy": dy}
