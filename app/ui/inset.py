"""The inset beside the controls: the frame magnified around the tip, with every box in its colour."""

from __future__ import annotations

import cv2
import numpy as np

from annotations.boxes import Box

# kind -> (colour, legend name, outline thickness in screen px)
BOX_STYLES: dict[str, tuple[tuple[int, int, int], str, float]] = {
    "a": ((255, 140, 0), "annotator A", 2.0),
    "b": ((0, 150, 255), "annotator B", 2.0),
    "consensus": ((40, 200, 70), "consensus", 2.0),
    "proposal": ((250, 230, 0), "tracker proposal", 2.0),
    "final": ((235, 40, 235), "final label", 3.0),
}
INSET_SIZE = 240


def covering(boxes) -> Box | None:
    """The smallest box around all of ``boxes`` (None ones left out): what the inset must show."""
    boxes = [box for box in boxes if box is not None]
    if not boxes:
        return None
    return Box(min(b.x1 for b in boxes), min(b.y1 for b in boxes), max(b.x2 for b in boxes), max(b.y2 for b in boxes))


def render_inset(frame: np.ndarray, boxes: dict[str, Box | None], focus: Box | None, *, size: int = INSET_SIZE,
                 caption: str = "") -> np.ndarray:
    """RGB strip: the magnified crop around ``focus`` with the boxes in their colours, and their legend beside it."""
    height, width = frame.shape[:2]
    if focus is None:
        cx, cy, side = width / 2.0, height / 2.0, min(width, height) / 4.0
    else:
        cx, cy = focus.center
        side = max(32.0, 3.0 * max(focus.width, focus.height), min(width, height) / 16.0)
    side_px = int(round(min(side, width, height)))
    x0 = int(round(min(max(cx - side_px / 2, 0), max(width - side_px, 0))))
    y0 = int(round(min(max(cy - side_px / 2, 0), max(height - side_px, 0))))
    crop = frame[y0 : y0 + side_px, x0 : x0 + side_px]
    zoom = size / side_px
    inset = cv2.resize(crop, (size, size), interpolation=cv2.INTER_NEAREST if zoom >= 2 else cv2.INTER_LINEAR)
    inset = cv2.cvtColor(inset, cv2.COLOR_GRAY2RGB)
    for kind, (color, _name, thickness) in BOX_STYLES.items():
        box = boxes.get(kind)
        if box is None:
            continue
        p1 = (int(round((box.x1 - x0) * zoom)), int(round((box.y1 - y0) * zoom)))
        p2 = (int(round((box.x2 - x0) * zoom)) - 1, int(round((box.y2 - y0) * zoom)) - 1)
        cv2.rectangle(inset, p1, p2, color, 2 if kind == "final" else 1, lineType=cv2.LINE_AA)
    legend = np.full((size, size, 3), 255, dtype=np.uint8)
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, size / 400.0
    line = int(size / 7.5)
    for row, (kind, (color, name, _)) in enumerate(BOX_STYLES.items()):
        y = int(line * (row + 0.9))
        present = boxes.get(kind) is not None
        cv2.rectangle(legend, (10, y - line // 3), (10 + line // 2, y + line // 6), color, -1 if present else 2)
        cv2.putText(legend, name, (18 + line // 2, y + line // 8), font, scale, (30, 30, 30) if present else (150, 150, 150),
                    1, cv2.LINE_AA)
    cv2.putText(legend, caption or f"x{zoom:.1f} around the tip", (10, int(line * 6.2)), font, scale * 0.9,
                (90, 90, 90), 1, cv2.LINE_AA)
    return np.concatenate([inset, np.full((size, 6, 3), 255, dtype=np.uint8), legend], axis=1)
