"""The timeline: one coloured cell per frame, by the frame's review status, drawn as the track of
the frame slider so that a click or a drag on it goes to that frame (the slider's own thumb
marks the frame shown).
"""

from __future__ import annotations

import base64

import cv2
import numpy as np

STATUS_COLORS: dict[str, tuple[int, int, int]] = {
    "confirmed": (46, 160, 67),
    "confirmed_absent": (140, 200, 150),
    "adjudicated": (40, 110, 220),
    "second_reader": (20, 170, 170),
    "single_a": (245, 150, 30),
    "single_b": (245, 150, 30),
    "disagreement": (215, 40, 40),
    "unlabeled": (175, 175, 175),
}
UNKNOWN_COLOR = (120, 120, 120)
FLAG_COLOR = (30, 30, 30)
LEGEND_ORDER = (
    ("confirmed", "confirmed"),
    ("adjudicated", "adjudicated"),
    ("second_reader", "second reader"),
    ("single_a", "single reader"),
    ("disagreement", "disagreement"),
    ("unlabeled", "unlabeled"),
)


def cell_edges(frames: int, width: int) -> np.ndarray:
    """Left edges of the frames' cells and the right edge of the last, in px: frame i is centred
    where the slider puts value i (i / (frames - 1) of the track), half cells at both ends."""
    if frames <= 1:
        return np.array([0, width])
    centres = np.arange(frames) / (frames - 1) * width
    edges = np.concatenate([[0.0], (centres[:-1] + centres[1:]) / 2.0, [float(width)]])
    return edges.round().astype(int)


def render_timeline(statuses: list[str], flagged: list[bool], *, width: int = 640, height: int = 24,
                    colors: dict[str, tuple[int, int, int]] = STATUS_COLORS) -> np.ndarray:
    """RGB strip: status colour per frame (``colors``) and a dark tick along the top of flagged frames."""
    frames = max(len(statuses), 1)
    strip = np.full((height, width, 3), 255, dtype=np.uint8)
    edges = cell_edges(frames, width)
    tick = max(3, height // 5)
    for index, status in enumerate(statuses):
        left, right = edges[index], max(edges[index + 1], edges[index] + 1)
        strip[:, left:right] = colors.get(status, UNKNOWN_COLOR)
        if flagged[index]:
            strip[:tick, left:right] = FLAG_COLOR
    return strip


def timeline_css(slider_uuid: str, strip: np.ndarray) -> str:
    """A style sheet that draws ``strip`` as the track of the slider ``slider_uuid``, tall enough to aim at."""
    ok, png = cv2.imencode(".png", cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 array
        raise RuntimeError("PNG encoding failed")
    data = base64.b64encode(png.tobytes()).decode("ascii")
    root = f'[id="{slider_uuid}"]'
    return (
        "<style>"
        f"{root} .mantine-Slider-trackContainer{{height:26px;cursor:pointer}}"
        f"{root} .mantine-Slider-track{{height:24px;background:url(data:image/png;base64,{data}) 0 0/100% 100% no-repeat}}"
        f"{root} .mantine-Slider-track::before{{background:transparent;border-radius:0}}"
        f"{root} .mantine-Slider-bar{{background:transparent}}"
        f"{root} .mantine-Slider-thumb{{height:30px !important;width:5px !important;background:#111 !important;"
        "border:1px solid #fff;border-radius:1px}"
        "</style>"
    )


def legend_html(entries: list[tuple[tuple[int, int, int], str]], *, thick: bool = False) -> str:
    """A compact inline legend: coloured swatch and name per entry."""
    items = []
    for (r, g, b), name in entries:
        swatch = (
            f"<span style='display:inline-block;width:14px;height:{4 if thick else 10}px;"
            f"background:rgb({r},{g},{b});margin-right:4px;vertical-align:middle;"
            f"{'' if thick else 'border-radius:2px;'}'></span>"
        )
        items.append(f"<span style='margin-right:10px;white-space:nowrap;font-size:0.8em'>{swatch}{name}</span>")
    return "<div style='line-height:1.6em'>" + "".join(items) + "</div>"


def status_legend_html() -> str:
    return legend_html([(STATUS_COLORS[key], label) for key, label in LEGEND_ORDER] + [(FLAG_COLOR, "flag tick")])
