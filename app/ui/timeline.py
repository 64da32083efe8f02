"""The timeline strip: one coloured cell per frame, by the frame's review status."""

from __future__ import annotations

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
CURSOR_COLOR = (0, 0, 0)
LEGEND_ORDER = (
    ("confirmed", "confirmed"),
    ("adjudicated", "adjudicated"),
    ("second_reader", "second reader"),
    ("single_a", "single reader"),
    ("disagreement", "disagreement"),
    ("unlabeled", "unlabeled"),
)


def render_timeline(statuses: list[str], flagged: list[bool], current: int, *, width: int = 640, height: int = 30) -> np.ndarray:
    """RGB strip: status colour per frame, a dark tick above flagged frames, a cursor under the current one."""
    frames = max(len(statuses), 1)
    strip = np.full((height, width, 3), 255, dtype=np.uint8)
    edges = np.linspace(0, width, frames + 1).round().astype(int)
    band_top, band_bottom = 6, height - 8
    for index, status in enumerate(statuses):
        left, right = edges[index], max(edges[index + 1], edges[index] + 1)
        strip[band_top:band_bottom, left:right] = STATUS_COLORS.get(status, UNKNOWN_COLOR)
        if flagged[index]:
            strip[0:4, left:right] = FLAG_COLOR
    if statuses and 0 <= current < frames:
        left, right = edges[current], max(edges[current + 1], edges[current] + 1)
        center = (left + right) // 2
        strip[band_bottom + 1 :, max(center - 3, 0) : center + 4] = CURSOR_COLOR
        strip[band_top:band_bottom, left:right] = np.minimum(strip[band_top:band_bottom, left:right], 255) // 2 + 64
    return strip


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
