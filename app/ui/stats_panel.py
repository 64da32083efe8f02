"""The Statistics tab: frame-wise agreement between the annotators, tracker confidence, the case summary."""

from __future__ import annotations

import threading

import numpy as np

from annotations.stats import CaseData, case_statistics, frame_series
from app.ui.plain_text import markdown_text
from viser import uplot

REFRESH_DELAY_S = 0.5


def series_of(states) -> tuple[np.ndarray, ...]:
    """Frame index, centre distance (px), IoU (from annotations.stats) and tracker confidence per frame."""
    series = frame_series(CaseData("", None, tuple(states)))
    confidence = [np.nan if s.proposal is None or s.proposal.confidence is None else s.proposal.confidence for s in states]
    return (
        np.asarray(series["frame"], dtype=np.float64),
        np.asarray(series["center_distance_px"], dtype=np.float64),
        np.asarray(series["iou"], dtype=np.float64),
        np.asarray(confidence, dtype=np.float64),
    )


def summary_markdown(name: str, pixel_spacing_mm: float | None, states) -> str:
    """The case's agreement summary (annotations.stats.case_statistics) as a few lines."""
    result = case_statistics(CaseData(name, pixel_spacing_mm, tuple(states)))

    def figure(block, key, digits=2):
        return "-" if not block or block.get(key) is None else f"{block[key]:.{digits}f}"

    distance_px, distance_mm, iou = result["center_distance_px"], result["center_distance_mm"], result["iou"]
    alpha = result["krippendorff_alpha"]
    states_text = ", ".join(f"{key.replace('_', ' ')} {value}" for key, value in result["states"].items() if value)
    lines = [
        f"**{markdown_text(name)}**: {result['frames']} frames, {result['pairs']} with both readers, "
        f"{result['trusted_frames']} trusted, confirmation rate {figure(result, 'confirmation_rate')}",
        f"Centre distance px: mean {figure(distance_px, 'mean')}, median {figure(distance_px, 'median')}, "
        f"p95 {figure(distance_px, 'p95')}",
    ]
    if distance_mm:
        lines.append(f"Centre distance mm: mean {figure(distance_mm, 'mean')}, p95 {figure(distance_mm, 'p95')}")
    lines.append(f"IoU: median {figure(iou, 'median')}, min {figure(iou, 'min')}")
    lines.append(f"Krippendorff alpha: x {figure(alpha, 'x', 3)}, y {figure(alpha, 'y', 3)}")
    lines.append(f"States: {states_text}")
    return "\n\n".join(lines)


class StatsPanel:
    def __init__(self, session, gui):
        self.session = session
        self.gui = gui
        empty = (np.zeros(2), np.full(2, np.nan))
        self.distance_plot = gui.add_uplot(
            empty,
            (uplot.Series(label="frame"), uplot.Series(label="centre distance A-B (px)", stroke="#d9534f", width=2)),
            title="Centre distance between annotators",
            scales={"x": uplot.Scale(time=False)},
            aspect=2.2,
        )
        self.agreement_plot = gui.add_uplot(
            (np.zeros(2), np.full(2, np.nan), np.full(2, np.nan)),
            (
                uplot.Series(label="frame"),
                uplot.Series(label="IoU A-B", stroke="#0a84ff", width=2),
                # Points, no line: a line would join frames across those without a proposal (uPlot breaks
                # lines only at nulls, and the data arrive as floats, NaN where there is none).
                uplot.Series(label="tracker confidence", stroke="#e0b000", width=0,
                             points={"show": True, "size": 5, "space": 0, "fill": "#e0b000", "stroke": "#e0b000"}),
            ),
            title="IoU and tracker confidence",
            scales={"x": uplot.Scale(time=False), "y": uplot.Scale(auto=False, range=(0.0, 1.0))},
            aspect=2.2,
        )
        self.summary = gui.add_markdown("")
        self._timer: threading.Timer | None = None
        self._timer_lock = threading.Lock()

    def refresh(self) -> None:
        session = self.session
        if session.case is None:
            return
        states = session.app.workspace.frame_states(session.case)
        frames, distance, iou, confidence = series_of(states)
        if len(frames) < 2:
            return
        if session.reading is not None:  # blind double reading: nothing of the other reader's work
            hidden = np.full(len(frames), np.nan)
            self.distance_plot.data = (frames, hidden)
            self.agreement_plot.data = (frames, hidden, hidden)
            self.summary.content = ("Hidden while you read: the agreement between the readers would show the "
                                    "other reading. Switch Mode to Review to see it.")
            return
        self.distance_plot.data = (frames, distance)
        self.agreement_plot.data = (frames, iou, confidence)
        self.summary.content = summary_markdown(session.case, session.info.pixel_spacing_mm, states)

    def refresh_soon(self) -> None:
        """Coalesce the refreshes of a burst of decisions or proposals into one."""
        with self._timer_lock:
            if self._timer is not None:
                return
            self._timer = threading.Timer(REFRESH_DELAY_S, self._refresh_now)
            self._timer.daemon = True
            self._timer.start()

    def cancel(self) -> None:
        """Drop a refresh still waiting (the session or the server is closing)."""
        with self._timer_lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None

    def _refresh_now(self) -> None:
        with self._timer_lock:
            self._timer = None
        try:
            self.refresh()
        except Exception as exc:  # a closed browser or workspace: nothing to show
            print(f"tiptrack: statistics not refreshed: {exc}")
