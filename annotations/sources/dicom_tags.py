"""Calibration and display values read from a DICOM header.

Values are looked up at the top level first, then in the shared and the first
per-frame functional group (enhanced multi-frame objects keep them there). A value
that is absent or malformed counts as absent: calibration falls back, never crashes.
"""

from __future__ import annotations

import math

from pydicom.dataset import Dataset

from annotations.sources.display import LINEAR, VOI_FUNCTIONS, Window

MAGNIFIED_SPACING = "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"

_GROUPS = ("SharedFunctionalGroupsSequence", "PerFrameFunctionalGroupsSequence")


def find_value(ds: Dataset, keyword: str):
    """The value of ``keyword`` at the top level or inside a functional group, else None."""
    value = ds.get(keyword)
    if value is not None and value != "":
        return value
    for group_keyword in _GROUPS:
        groups = ds.get(group_keyword)
        if not groups:
            continue
        for element in groups[0]:
            if element.VR != "SQ" or not element.value:
                continue
            value = element.value[0].get(keyword)
            if value is not None and value != "":
                return value
    return None


def _numbers(value) -> list[float]:
    if value is None:
        return []
    single = isinstance(value, (str, bytes)) or not hasattr(value, "__iter__")
    items = [value] if single else list(value)
    numbers = []
    for item in items:
        try:
            number = float(item)
        except (TypeError, ValueError):
            return []
        if not math.isfinite(number):
            return []
        numbers.append(number)
    return numbers


def _first_positive(value) -> float | None:
    numbers = _numbers(value)
    return numbers[0] if numbers and numbers[0] > 0 else None


def _spacing(value) -> float | None:
    """One spacing in mm from a row/column pair (their mean where pixels are not square)."""
    numbers = _numbers(value)[:2]
    if not numbers or any(number <= 0 for number in numbers):
        return None
    return sum(numbers) / len(numbers)


def pixel_spacing(ds: Dataset) -> tuple[float | None, str | None]:
    """Spacing at the detector corrected to the isocentre where the header allows it."""
    imager = _spacing(find_value(ds, "ImagerPixelSpacing"))
    if imager is not None:
        magnification = _first_positive(find_value(ds, "EstimatedRadiographicMagnificationFactor"))
        if magnification is not None:
            return imager / magnification, MAGNIFIED_SPACING
        return imager, "ImagerPixelSpacing"
    spacing = _spacing(find_value(ds, "PixelSpacing"))
    if spacing is not None:
        return spacing, "PixelSpacing"
    return None, None


def frame_time_ms(ds: Dataset) -> float | None:
    frame_time = _first_positive(find_value(ds, "FrameTime"))
    if frame_time is not None:
        return frame_time
    for keyword in ("CineRate", "RecommendedDisplayFrameRate"):
        rate = _first_positive(find_value(ds, keyword))
        if rate is not None:
            return 1000.0 / rate
    # The first increment of a FrameTimeVector is 0 by definition (PS3.3 C.7.6.5.1.2).
    increments = [value for value in _numbers(find_value(ds, "FrameTimeVector"))[1:] if value > 0]
    if increments:
        return sum(increments) / len(increments)
    return None


def window(ds: Dataset) -> Window | None:
    """The first VOI window of the header (the one a viewer shows by default)."""
    centers = _numbers(find_value(ds, "WindowCenter"))
    widths = _numbers(find_value(ds, "WindowWidth"))
    if not centers or not widths or widths[0] <= 0:
        return None
    function = str(find_value(ds, "VOILUTFunction") or LINEAR).strip().upper()
    if function not in VOI_FUNCTIONS:
        function = LINEAR
    if function == LINEAR and widths[0] < 1:
        return None
    return Window(center=centers[0], width=widths[0], function=function)


def rescale(ds: Dataset) -> tuple[float, float]:
    slope = _numbers(find_value(ds, "RescaleSlope"))
    intercept = _numbers(find_value(ds, "RescaleIntercept"))
    return (slope[0] if slope and slope[0] != 0 else 1.0), (intercept[0] if intercept else 0.0)
