"""The one box type of tiptrack and its one coordinate convention.

A box is ``[x1, y1, x2, y2]`` in pixel coordinates of the frame: x to the right,
y down, ``(0, 0)`` the top-left corner of the top-left pixel, so the centre of
pixel ``(col, row)`` is ``(col + 0.5, row + 0.5)``. Every conversion to and from
other layouts (x/y/w/h, centre/size, normalised) lives here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence


@dataclass(frozen=True)
class Box:
    x1: float
    y1: float
    x2: float
    y2: float

    def __post_init__(self) -> None:
        values = (self.x1, self.y1, self.x2, self.y2)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise ValueError(f"box coordinates must be finite numbers, got {list(values)}")
        if not (self.x1 < self.x2 and self.y1 < self.y2):
            raise ValueError(f"box needs x1 < x2 and y1 < y2, got {list(values)}")
        for name, value in zip(("x1", "y1", "x2", "y2"), values):
            object.__setattr__(self, name, float(value))

    # --- construction -------------------------------------------------------------
    @classmethod
    def from_corners(cls, xa: float, ya: float, xb: float, yb: float) -> "Box":
        """Two opposite corners in any order (as LabelMe stores rectangles)."""
        return cls(min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb))

    @classmethod
    def from_center(cls, cx: float, cy: float, width: float, height: float | None = None) -> "Box":
        height = width if height is None else height
        return cls(cx - width / 2, cy - height / 2, cx + width / 2, cy + height / 2)

    @classmethod
    def from_xywh(cls, x: float, y: float, width: float, height: float) -> "Box":
        return cls(x, y, x + width, y + height)

    @classmethod
    def from_normalized_cxcywh(
        cls, cx: float, cy: float, width: float, height: float, image_width: int, image_height: int
    ) -> "Box":
        """The inverse of ``as_normalized_cxcywh`` (YOLO label lines)."""
        return cls.from_center(cx * image_width, cy * image_height, width * image_width, height * image_height)

    @classmethod
    def from_list(cls, values: Sequence[float]) -> "Box":
        if len(values) != 4:
            raise ValueError(f"a box has four numbers [x1, y1, x2, y2], got {list(values)}")
        return cls(*(float(v) for v in values))

    # --- views --------------------------------------------------------------------
    @property
    def width(self) -> float:
        return self.x2 - self.x1

    @property
    def height(self) -> float:
        return self.y2 - self.y1

    @property
    def area(self) -> float:
        return self.width * self.height

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x1 + self.x2) / 2, (self.y1 + self.y2) / 2)

    def as_list(self, ndigits: int | None = None) -> list[float]:
        values = [self.x1, self.y1, self.x2, self.y2]
        return values if ndigits is None else [round(v, ndigits) for v in values]

    def as_xywh(self) -> tuple[float, float, float, float]:
        return (self.x1, self.y1, self.width, self.height)

    def as_normalized_cxcywh(self, image_width: int, image_height: int) -> tuple[float, float, float, float]:
        cx, cy = self.center
        return (cx / image_width, cy / image_height, self.width / image_width, self.height / image_height)

    # --- geometry -----------------------------------------------------------------
    def scaled(self, factor: float) -> "Box":
        """The box in an image resized by ``factor`` (a pixel corner maps to itself times it)."""
        return Box(self.x1 * factor, self.y1 * factor, self.x2 * factor, self.y2 * factor)

    def intersection(self, other: "Box") -> float:
        w = min(self.x2, other.x2) - max(self.x1, other.x1)
        h = min(self.y2, other.y2) - max(self.y1, other.y1)
        return w * h if w > 0 and h > 0 else 0.0

    def iou(self, other: "Box") -> float:
        inter = self.intersection(other)
        return inter / (self.area + other.area - inter)

    def center_distance(self, other: "Box") -> float:
        (ax, ay), (bx, by) = self.center, other.center
        return math.hypot(ax - bx, ay - by)

    def is_inside(self, image_width: int, image_height: int) -> bool:
        return self.x1 >= 0 and self.y1 >= 0 and self.x2 <= image_width and self.y2 <= image_height

    def clipped(self, image_width: int, image_height: int) -> "Box | None":
        """The part inside the image, or None when nothing of it is."""
        x1, y1 = max(self.x1, 0.0), max(self.y1, 0.0)
        x2, y2 = min(self.x2, float(image_width)), min(self.y2, float(image_height))
        return Box(x1, y1, x2, y2) if x1 < x2 and y1 < y2 else None

    def translated(self, dx: float, dy: float) -> "Box":
        return Box(self.x1 + dx, self.y1 + dy, self.x2 + dx, self.y2 + dy)

    def with_size(self, width: float, height: float) -> "Box":
        cx, cy = self.center
        return Box.from_center(cx, cy, width, height)


def mean_box(boxes: Iterable[Box]) -> Box:
    """Coordinate-wise mean: the consensus of readers that agree."""
    boxes = list(boxes)
    if not boxes:
        raise ValueError("mean_box needs at least one box")
    n = len(boxes)
    return Box(
        sum(b.x1 for b in boxes) / n,
        sum(b.y1 for b in boxes) / n,
        sum(b.x2 for b in boxes) / n,
        sum(b.y2 for b in boxes) / n,
    )


def parse_box_argument(text: str) -> Box:
    """``X1,Y1,X2,Y2`` as given on the command line."""
    parts = [p.strip() for p in text.split(",")]
    try:
        return Box.from_list([float(p) for p in parts])
    except ValueError as exc:
        raise ValueError(f"expected X1,Y1,X2,Y2 with x1 < x2 and y1 < y2, got {text!r}: {exc}") from None
