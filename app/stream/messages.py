"""The one JSON message per frame of ``tiptrack stream`` (see cli-contract.md)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from annotations.boxes import Box


@dataclass(frozen=True)
class TipMessage:
    frame: int
    t_capture: float
    t_publish: float
    box: Box
    confidence: float
    lost: bool

    @property
    def center(self) -> tuple[float, float]:
        return self.box.center

    def to_json(self) -> bytes:
        cx, cy = self.box.center
        return json.dumps(
            {
                "frame": self.frame,
                "t_capture": round(self.t_capture, 6),
                "t_publish": round(self.t_publish, 6),
                "box": self.box.as_list(3),
                "center": [round(cx, 3), round(cy, 3)],
                "confidence": round(float(self.confidence), 4),
                "lost": bool(self.lost),
            }
        ).encode("utf-8")

    @classmethod
    def from_json(cls, data: bytes | str) -> "TipMessage":
        """Parse and validate one message; ValueError names what is wrong."""
        try:
            obj = json.loads(data)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"message is not JSON: {exc}") from None
        if not isinstance(obj, dict):
            raise ValueError("message is not a JSON object")
        expected = {"frame", "t_capture", "t_publish", "box", "center", "confidence", "lost"}
        if set(obj) != expected:
            raise ValueError(f"message keys {sorted(obj)} differ from {sorted(expected)}")
        if not isinstance(obj["frame"], int) or obj["frame"] < 0:
            raise ValueError(f"frame must be a non-negative integer, got {obj['frame']!r}")
        for key in ("t_capture", "t_publish", "confidence"):
            if not isinstance(obj[key], (int, float)) or not math.isfinite(obj[key]):
                raise ValueError(f"{key} must be a finite number, got {obj[key]!r}")
        if not 0.0 <= obj["confidence"] <= 1.0:
            raise ValueError(f"confidence must be in [0, 1], got {obj['confidence']!r}")
        if not isinstance(obj["lost"], bool):
            raise ValueError(f"lost must be true or false, got {obj['lost']!r}")
        box = Box.from_list(obj["box"])
        cx, cy = box.center
        if len(obj["center"]) != 2 or abs(obj["center"][0] - cx) > 1e-2 or abs(obj["center"][1] - cy) > 1e-2:
            raise ValueError(f"center {obj['center']!r} is not the centre of box {obj['box']!r}")
        return cls(obj["frame"], float(obj["t_capture"]), float(obj["t_publish"]), box, float(obj["confidence"]), obj["lost"])
