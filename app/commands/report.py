"""``tiptrack report WORKSPACE --out DIR``: annotator agreement as JSON, Markdown and plots."""

from __future__ import annotations

import argparse
from pathlib import Path

from annotations.atomic import write_bytes_atomic, write_json_atomic
from annotations.safe_paths import safe_file_name
from annotations.stats import CaseData, case_statistics, frame_series, overall_statistics
from annotations.stats_plots import agreement_over_frames, offset_scatter
from annotations.store import Workspace
from app.commands._output import writing

NAME = "report"
HELP = "agreement statistics of the two annotators (JSON, Markdown and PNG plots)"
DESCRIPTION = """\
For every case of WORKSPACE and overall: centre distance A-B (mean, median, 95th
percentile) in px and mm, the IoU distribution, each annotator's systematic offset
against the final label, the confirmation rate and Krippendorff's alpha (interval) on
the tip x and y. Writes DIR/report.json, DIR/report.md and, per case,
CASE_agreement.png (centre distance and IoU frame by frame) and CASE_offsets.png
(scatter of B-minus-A offsets), plus offsets_all.png."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    parser.add_argument("--out", metavar="DIR", required=True, help="folder for report.json, report.md and the PNG plots")


def _number(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _percent(value) -> str:
    return "-" if value is None else f"{100 * value:.1f}%"


def _markdown(report: dict) -> str:
    lines = [f"# Annotator agreement: {report['workspace']}", ""]
    lines += [
        "| case | frames | pairs | confirmed | dist px mean / median / p95 | dist mm mean / median / p95 "
        "| IoU q1 / median / q3 | alpha x / y |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for stats in report["cases"] + [dict(report["overall"], case="**overall**")]:
        px, mm, iou, alpha = stats["center_distance_px"], stats["center_distance_mm"], stats["iou"], stats["krippendorff_alpha"]
        lines.append(
            f"| {stats['case']} | {stats['frames']} | {stats['pairs']} | {_percent(stats['confirmation_rate'])} | "
            + (" / ".join(_number(px[k]) for k in ("mean", "median", "p95")) if px else "-") + " | "
            + (" / ".join(_number(mm[k], 3) for k in ("mean", "median", "p95")) if mm else "-") + " | "
            + (" / ".join(_number(iou[k], 3) for k in ("q1", "median", "q3")) if iou else "-") + " | "
            + f"{_number(alpha['x'], 4)} / {_number(alpha['y'], 4)} |"
        )
    lines += ["", "## Systematic offsets against the final label (px, x right, y down)", "",
              "| case | A dx | A dy | B dx | B dy |", "|---|---|---|---|---|"]
    for stats in report["cases"] + [dict(report["overall"], case="**overall**")]:
        a, b = stats["offset_vs_final"]["annotator_a"], stats["offset_vs_final"]["annotator_b"]
        lines.append(f"| {stats['case']} | {_number(a['dx'])} | {_number(a['dy'])} | {_number(b['dx'])} | {_number(b['dy'])} |")
    lines += ["", "## States", "", "| case | " + " | ".join(report["overall"]["states"]) + " |",
              "|---" * (len(report["overall"]["states"]) + 1) + "|"]
    for stats in report["cases"] + [dict(report["overall"], case="**overall**")]:
        lines.append(f"| {stats['case']} | " + " | ".join(str(v) for v in stats["states"].values()) + " |")
    lines += ["", "## Plots", ""]
    for plot in report["plots"]:
        lines.append(f"![{plot}]({plot})")
    lines.append("")
    return "\n".join(lines)


def _plots(infos, cases):
    """(file name, PNG bytes) of every plot: two per case, then the offsets of all cases."""
    all_dx, all_dy, used_stems = [], [], set()
    for info, case in zip(infos, cases):
        limit, unit = info.thresholds.center_limit(info.pixel_spacing_mm)
        limit_px = limit / info.pixel_spacing_mm if unit == "mm" else limit
        stem = safe_file_name(case.name)
        while stem in used_stems:
            stem += "_"
        used_stems.add(stem)
        series = frame_series(case)
        all_dx += series["dx"]
        all_dy += series["dy"]
        yield f"{stem}_agreement.png", agreement_over_frames(series, f"{case.name}: A vs B", limit_px, info.thresholds.min_iou)
        yield f"{stem}_offsets.png", offset_scatter(series["dx"], series["dy"], f"{case.name}: B - A", limit_px)
    yield "offsets_all.png", offset_scatter(all_dx, all_dy, "all cases: B - A")


def run(args: argparse.Namespace) -> int:
    from app import __version__

    out = Path(args.out)
    with Workspace.open(args.workspace) as workspace:
        infos = workspace.cases()
        cases = [CaseData.from_store(workspace, info.name) for info in infos]
    plots: list[str] = []
    with writing(out, "the report"):
        for name, data in _plots(infos, cases):
            write_bytes_atomic(out / name, data)
            plots.append(name)
        report = {
            "tool_version": __version__,
            "workspace": str(Path(args.workspace).resolve()),
            "cases": [case_statistics(case) for case in cases],
            "overall": overall_statistics(cases),
            "plots": plots,
        }
        write_json_atomic(out / "report.json", report)
        write_bytes_atomic(out / "report.md", _markdown(report).encode("utf-8"))
    overall = report["overall"]
    print(f"{len(cases)} case(s), {overall['frames']} frames, {overall['pairs']} with two boxes -> {out}/report.json, report.md, "
          f"{len(plots)} plot(s)")
    return 0
