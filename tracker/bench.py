"""The tracking benchmark: trackers side by side on sequences with ground truth.

Every tracker is initialised on the first labelled frame's true box (frame 0 for the
synthetic cases and tracking exports) and never re-initialised. Frames where the tip
is not visible (no true box) are tracked through but not scored.

Per tracker, over all scored frames of all sequences: centre error in px and mm
(mean, std, min, max), mean IoU, failure rate (share of frames with a centre error
above ``failure_px``, 5 px by default), frames per second of the tracking loop and the
per-frame latency p50/p95. Written as ``bench.json`` and ``bench.md``, with one plot
of frame-wise centre error per sequence (``errors_<sequence>.png``).
"""

from __future__ import annotations

import math
import re
from io import BytesIO
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from annotations.atomic import write_bytes_atomic, write_json_atomic
from tracker.base import Tracker
from tracker.bench_data import BenchSequence
from tracker.loop import track_frames

FAILURE_PX = 5.0


@dataclass
class SequenceResult:
    sequence: str
    tracker: str
    frames: list[int]  # scored frame indices
    center_errors_px: list[float]  # per scored frame
    ious: list[float]
    latencies_ms: list[float]  # per update (scored or not)
    loop_seconds: float
    pixel_spacing_mm: float | None
    all_frames: list[int] = field(default_factory=list)  # every tracked frame, for the curves
    all_errors_px: list[float | None] = field(default_factory=list)  # None where not scored


def evaluate(tracker: Tracker, sequence: BenchSequence, tracker_name: str) -> SequenceResult:
    start = sequence.first_labelled
    if start is None:
        raise ValueError(f"sequence {sequence.name} has no labelled frame")
    indices = list(range(start, len(sequence)))
    run = track_frames(tracker, [sequence.frames[i] for i in indices], sequence.boxes[start], indices)
    result = SequenceResult(sequence.name, tracker_name, [], [], [], [], run.loop_seconds, sequence.pixel_spacing_mm)
    for item in run.frames:
        truth = sequence.boxes[item.frame]
        result.latencies_ms.append(item.latency_ms)
        result.all_frames.append(item.frame)
        if truth is None:
            result.all_errors_px.append(None)
            continue
        error = item.box.center_distance(truth)
        result.frames.append(item.frame)
        result.center_errors_px.append(error)
        result.ious.append(item.box.iou(truth))
        result.all_errors_px.append(error)
    return result


def _stats(values: Sequence[float]) -> dict:
    if not len(values):
        return {"mean": None, "std": None, "min": None, "max": None}
    array = np.asarray(values, dtype=float)
    return {"mean": float(array.mean()), "std": float(array.std()), "min": float(array.min()), "max": float(array.max())}


def run_bootstrap(case_errors: Sequence[np.ndarray], failure_px: float = FAILURE_PX, resamples: int = 2000,
                  seed: int = 0) -> dict:
    """95 % percentile intervals of the pooled mean centre error and failure rate, resampling
    whole runs with replacement (frames of one run are not independent: a lost run fails for
    tens of frames). A fixed seed: the same runs give the same interval."""
    if not case_errors:
        return {"mean_center_error_px_ci95": None, "failure_rate_ci95": None}
    sums = np.array([e.sum() for e in case_errors])
    failures = np.array([(e > failure_px).sum() for e in case_errors], np.float64)
    counts = np.array([e.size for e in case_errors], np.float64)
    picks = np.random.default_rng(seed).integers(0, len(case_errors), (resamples, len(case_errors)))
    frames = counts[picks].sum(axis=1)
    return {"mean_center_error_px_ci95": _interval95(sums[picks].sum(axis=1) / frames),
            "failure_rate_ci95": _interval95(failures[picks].sum(axis=1) / frames)}


def _interval95(values: np.ndarray) -> list[float]:
    return [round(float(v), 4) for v in np.percentile(values, [2.5, 97.5])]


def summarize(results: Sequence[SequenceResult], failure_px: float = FAILURE_PX) -> dict:
    """Pooled metrics of one tracker's results (one per sequence)."""
    errors = [e for r in results for e in r.center_errors_px]
    scored = [np.asarray(r.center_errors_px) for r in results if r.center_errors_px]
    errors_mm = [e * r.pixel_spacing_mm for r in results if r.pixel_spacing_mm for e in r.center_errors_px]
    has_mm = all(r.pixel_spacing_mm for r in results) and bool(errors_mm)
    latencies = [v for r in results for v in r.latencies_ms]
    updates = len(latencies)
    seconds = sum(r.loop_seconds for r in results)
    return {
        "frames_scored": len(errors),
        "frames_tracked": updates,
        "center_error_px": _stats(errors),
        "center_error_mm": _stats(errors_mm) if has_mm else _stats([]),
        "iou": float(np.mean([i for r in results for i in r.ious])) if errors else None,
        "failure_rate": float(np.mean(np.asarray(errors) > failure_px)) if errors else None,
        **run_bootstrap(scored if len(scored) > 1 else [], failure_px),  # a spread needs two sequences
        "fps": updates / seconds if seconds > 0 else None,
        "latency_ms": {
            "p50": float(np.percentile(latencies, 50)) if latencies else None,
            "p95": float(np.percentile(latencies, 95)) if latencies else None,
        },
    }


def run_bench(sequences: Sequence[BenchSequence], trackers: dict[str, Callable[[], Tracker]],
              failure_px: float = FAILURE_PX, progress: Callable[[str, str, dict], None] | None = None) -> dict:
    """Run every tracker (a factory per name, called once per sequence) on every sequence."""
    by_tracker: dict[str, list[SequenceResult]] = {name: [] for name in trackers}
    versions: dict[str, str] = {}
    for sequence in sequences:
        for name, make in trackers.items():
            tracker = make()
            versions[name] = tracker.model_version
            result = evaluate(tracker, sequence, name)
            by_tracker[name].append(result)
            if progress:
                progress(sequence.name, name, summarize([result], failure_px))
    report = {
        "failure_px": failure_px,
        "sequences": [{"name": s.name, "frames": len(s), "scored": _scored_frames(s),
                       "pixel_spacing_mm": s.pixel_spacing_mm} for s in sequences],
        "trackers": {},
    }
    for name, results in by_tracker.items():
        entry = summarize(results, failure_px)
        entry["model_version"] = versions.get(name)
        entry["per_sequence"] = {r.sequence: summarize([r], failure_px) for r in results}
        entry["curves"] = {r.sequence: {"frames": r.all_frames, "center_error_px": r.all_errors_px} for r in results}
        report["trackers"][name] = entry
    return report


def _scored_frames(sequence: BenchSequence) -> int:
    start = sequence.first_labelled
    return 0 if start is None else sum(box is not None for box in sequence.boxes[start + 1:])


# --- reports -------------------------------------------------------------------------
def _fmt(value, digits: int = 2) -> str:
    return "n/a" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def markdown_table(report: dict) -> str:
    header = ("| tracker | mean px | 95 % CI px | std px | min px | max px | mean mm | std mm | min mm | max mm "
              "| IoU | failure | 95 % CI | fps | p50 ms | p95 ms |")
    rule = "|" + "---|" * (header.count("|") - 1)
    rows = [header, rule]
    for name, entry in report["trackers"].items():
        px, mm = entry["center_error_px"], entry["center_error_mm"]
        failure = entry["failure_rate"]
        mean_ci, failure_ci = entry.get("mean_center_error_px_ci95"), entry.get("failure_rate_ci95")
        rows.append("| " + " | ".join([
            name, _fmt(px["mean"]), "n/a" if mean_ci is None else f"{mean_ci[0]:.2f}-{mean_ci[1]:.2f}",
            _fmt(px["std"]), _fmt(px["min"]), _fmt(px["max"]),
            _fmt(mm["mean"], 3), _fmt(mm["std"], 3), _fmt(mm["min"], 3), _fmt(mm["max"], 3),
            _fmt(entry["iou"], 3), "n/a" if failure is None else f"{100 * failure:.1f}%",
            "n/a" if failure_ci is None else f"{100 * failure_ci[0]:.1f}-{100 * failure_ci[1]:.1f}%",
            _fmt(entry["fps"], 1), _fmt(entry["latency_ms"]["p50"]), _fmt(entry["latency_ms"]["p95"]),
        ]) + " |")
    scored = sum(s["scored"] for s in report["sequences"])
    notes = (f"\n{len(report['sequences'])} sequence(s), {scored} scored frame(s) (tip visible, after the init frame); "
             f"failure = centre error > {report['failure_px']:g} px; init on the first frame's true box, no re-init; "
             "95 % CI: bootstrap over sequences.\n")
    versions = ", ".join(f"{name} = {entry['model_version']}" for name, entry in report["trackers"].items()
                         if entry.get("model_version") and entry["model_version"] != name)
    if versions:
        notes += f"Model versions: {versions}.\n"
    return "\n".join(rows) + "\n" + notes


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


def plot_curves(report: dict, out_dir: Path) -> list[Path]:
    """One PNG per sequence: frame-wise centre error of every tracker."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for sequence in report["sequences"]:
        figure, axes = plt.subplots(figsize=(9, 4), dpi=100)
        hidden_drawn = False
        for name, entry in report["trackers"].items():
            curve = entry["curves"][sequence["name"]]
            errors = np.array([np.nan if e is None else e for e in curve["center_error_px"]], dtype=float)
            axes.plot(curve["frames"], errors, label=name, linewidth=1.2)
            if not hidden_drawn:
                for frame, error in zip(curve["frames"], curve["center_error_px"]):
                    if error is None:
                        axes.axvspan(frame - 0.5, frame + 0.5, color="0.85", linewidth=0)
                hidden_drawn = True
        axes.axhline(report["failure_px"], color="k", linestyle="--", linewidth=0.8,
                     label=f"failure ({report['failure_px']:g} px)")
        axes.set_yscale("symlog", linthresh=1.0)
        axes.set_ylim(bottom=0.0)
        axes.set_xlabel("frame")
        axes.set_ylabel("centre error (px)")
        axes.set_title(f"{sequence['name']}: centre error per frame (grey: tip not visible)")
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize=7, ncol=2, loc="upper left")
        figure.tight_layout()
        path = out_dir / f"errors_{_safe_name(sequence['name'])}.png"
        buffer = BytesIO()
        figure.savefig(buffer, format="png")
        plt.close(figure)
        write_bytes_atomic(path, buffer.getvalue())
        paths.append(path)
    return paths


def write_reports(report: dict, out_dir: str | Path) -> dict[str, Path]:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    table = markdown_table(report)
    json_path = write_json_atomic(out_dir / "bench.json", _json_ready(report))
    md_path = write_bytes_atomic(out_dir / "bench.md", ("# Tracking benchmark\n\n" + table).encode("utf-8"))
    plots = plot_curves(report, out_dir)
    return {"json": json_path, "markdown": md_path, "plots": plots, "table": table}


def _json_ready(value):
    """Floats rounded for reading; NaN and infinity (never expected) become null."""
    if isinstance(value, dict):
        return {k: _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, float):
        return round(value, 4) if math.isfinite(value) else None
    return value
