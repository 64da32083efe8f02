"""PNG plots of annotator agreement (matplotlib, Agg: no display needed)."""

from __future__ import annotations

import io
import math

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _png(figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110)
    _pyplot().close(figure)
    return buffer.getvalue()


def agreement_over_frames(series: dict, title: str, center_limit_px: float | None = None, min_iou: float | None = None) -> bytes:
    """Two panels: centre distance A-B (px) and IoU, frame by frame."""
    plt = _pyplot()
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    frames = np.asarray(series["frame"])
    distances = np.asarray(series["center_distance_px"], dtype=float)
    ious = np.asarray(series["iou"], dtype=float)
    top.plot(frames, distances, marker=".", linewidth=1)
    if center_limit_px:
        top.axhline(center_limit_px, color="tab:red", linestyle="--", linewidth=1, label="agreement limit")
        top.legend(loc="upper right", fontsize=8)
    if np.nanmax(distances, initial=0.0) > 10 * (center_limit_px or 1.0):
        # Gross errors (tens of px) would flatten the jitter near the limit: log beyond it.
        top.set_yscale("symlog", linthresh=center_limit_px or 1.0)
    top.set_ylim(bottom=0)
    top.set_ylabel("centre distance A-B (px)")
    top.set_title(title)
    top.grid(alpha=0.3)
    bottom.plot(frames, ious, marker=".", linewidth=1, color="tab:green")
    if min_iou is not None:
        bottom.axhline(min_iou, color="tab:red", linestyle="--", linewidth=1)
    bottom.set_ylim(-0.02, 1.02)
    bottom.set_ylabel("IoU A-B")
    bottom.set_xlabel("frame")
    bottom.grid(alpha=0.3)
    missing = int(np.isnan(distances).sum())
    if missing:
        bottom.text(0.01, 0.04, f"{missing} frame(s) without two boxes", transform=bottom.transAxes, fontsize=8)
    figure.tight_layout()
    return _png(figure)


def offset_scatter(dx, dy, title: str, center_limit_px: float | None = None) -> bytes:
    """Scatter of B's box centre minus A's, one dot per frame with two boxes."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(5, 5))
    dx = np.asarray(dx, dtype=float)
    dy = np.asarray(dy, dtype=float)
    keep = ~(np.isnan(dx) | np.isnan(dy))
    dx, dy = dx[keep], dy[keep]
    axes.scatter(dx, dy, s=12, alpha=0.6)
    if dx.size:
        axes.scatter([dx.mean()], [dy.mean()], marker="x", s=80, color="tab:red", label=f"mean ({dx.mean():.2f}, {dy.mean():.2f})")
        mx, my = float(np.median(dx)), float(np.median(dy))
        axes.scatter([mx], [my], marker="+", s=80, color="black", label=f"median ({mx:.2f}, {my:.2f})")
        axes.legend(loc="upper right", fontsize=8)
    if center_limit_px:
        angle = np.linspace(0, 2 * math.pi, 200)
        axes.plot(center_limit_px * np.cos(angle), center_limit_px * np.sin(angle), "--", color="tab:red", linewidth=1)
    extent = max(3.0, float(np.percentile(np.abs(np.concatenate([dx, dy])), 98)) * 1.2 if dx.size else 3.0)
    outside = int(np.sum((np.abs(dx) > extent) | (np.abs(dy) > extent)))
    if outside:
        axes.text(0.02, 0.02, f"{outside} pair(s) beyond the axes (gross disagreements)", transform=axes.transAxes, fontsize=8)
    axes.set_xlim(-extent, extent)
    axes.set_ylim(extent, -extent)  # image convention: y down
    axes.axhline(0, color="grey", linewidth=0.5)
    axes.axvline(0, color="grey", linewidth=0.5)
    axes.set_aspect("equal")
    axes.set_xlabel("dx = B - A (px)")
    axes.set_ylabel("dy = B - A (px, down)")
    axes.set_title(title)
    axes.grid(alpha=0.3)
    figure.tight_layout()
    return _png(figure)
