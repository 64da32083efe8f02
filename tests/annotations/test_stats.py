"""Agreement statistics on a real workspace built from constructed readings, and the report command."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from annotations.boxes import Box
from annotations.readings import Reading
from annotations.stats import CaseData, case_statistics, frame_series, krippendorff_interval, overall_statistics
from annotations.store import SequenceFacts, Workspace
from app.cli import main

FRAMES = 8


def reading(frame, who, box):
    return Reading(frame, f"annotator_{who}/frame_{frame:04d}.json", f"{who}{frame}", () if box is None else (box,))


@pytest.fixture
def workspace(tmp_path):
    """Frames 0-5: B is A shifted by (+1, 0) px, tips moving along x; 6: disagreement; 7: only A."""
    a, b = {}, {}
    for frame in range(6):
        box = Box.from_center(100 + 10 * frame, 200 + 5 * frame, 12)
        a[frame] = reading(frame, "a", box)
        b[frame] = reading(frame, "b", box.translated(1, 0))
    a[6] = reading(6, "a", Box.from_center(300, 300, 12))
    b[6] = reading(6, "b", Box.from_center(330, 300, 12))
    a[7] = reading(7, "a", Box.from_center(50, 50, 12))
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        for name, spacing in (("calibrated", 0.25), ("plain", None)):
            facts = SequenceFacts(path=f"/data/{name}.dcm", frames=FRAMES, height=512, width=512, pixel_spacing_mm=spacing)
            ws.import_readings(name, facts, a, b, a_dir="a", b_dir="b")
        yield ws


def test_case_statistics(workspace):
    stats = case_statistics(CaseData.from_store(workspace, "calibrated"))
    assert stats["frames"] == FRAMES and stats["pairs"] == 7
    distances = [1.0] * 6 + [30.0]
    assert stats["center_distance_px"]["mean"] == pytest.approx(np.mean(distances), abs=1e-4)
    assert stats["center_distance_px"]["median"] == pytest.approx(1.0)
    assert stats["center_distance_px"]["p95"] == pytest.approx(np.percentile(distances, 95), abs=1e-4)
    assert stats["center_distance_mm"]["mean"] == pytest.approx(np.mean(distances) * 0.25, abs=1e-4)
    iou_shift = Box.from_center(0, 0, 12).iou(Box.from_center(1, 0, 12))
    assert stats["iou"]["median"] == pytest.approx(iou_shift, abs=1e-4)
    assert stats["iou"]["min"] == 0.0 and sum(stats["iou"]["histogram"]["counts"]) == 7
    # Against the consensus of confirmed frames, A sits half a pixel left and B half a pixel right.
    assert stats["offset_vs_final"]["annotator_a"] == {"dx": -0.5, "dy": 0.0, "n": 6}
    assert stats["offset_vs_final"]["annotator_b"] == {"dx": 0.5, "dy": 0.0, "n": 6}
    assert stats["confirmation_rate"] == pytest.approx(6 / 8)
    assert stats["protocol_states"]["disagreement"] == 1 and stats["protocol_states"]["single_a"] == 1
    assert stats["krippendorff_alpha"]["y"] == pytest.approx(1.0)
    assert 0.9 < stats["krippendorff_alpha"]["x"] < 1.0


def test_review_decisions_move_the_offsets(workspace):
    workspace.decide("calibrated", 6, "dr_c", "accept_a")
    stats = case_statistics(CaseData.from_store(workspace, "calibrated"))
    assert stats["offset_vs_final"]["annotator_b"]["n"] == 7
    assert stats["offset_vs_final"]["annotator_b"]["dx"] == pytest.approx((0.5 * 6 + 30) / 7, abs=1e-4)
    assert stats["states"]["adjudicated"] == 1


def test_overall_pools_cases_and_mm_only_where_calibrated(workspace):
    cases = [CaseData.from_store(workspace, name) for name in ("calibrated", "plain")]
    overall = overall_statistics(cases)
    assert overall["cases"] == 2 and overall["calibrated_cases"] == 1
    assert overall["pairs"] == 14 and overall["center_distance_mm"]["n"] == 7
    assert case_statistics(cases[1])["center_distance_mm"] is None


def test_krippendorff_alpha_edge_cases():
    assert krippendorff_interval([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == pytest.approx(1.0)
    assert krippendorff_interval([1.0, np.nan], [1.0, 2.0]) is None  # one pairable unit
    assert krippendorff_interval([5.0, 5.0], [5.0, 5.0]) is None
    assert krippendorff_interval([1.0, 2.0, 3.0, 4.0], [4.0, 1.0, 3.0, 2.0]) < 0.2


def test_frame_series_has_nan_where_a_pair_is_missing(workspace):
    series = frame_series(CaseData.from_store(workspace, "calibrated"))
    assert series["frame"] == list(range(FRAMES))
    assert series["dx"][:6] == [1.0] * 6 and np.isnan(series["center_distance_px"][7])


def test_report_command_writes_json_markdown_and_pngs(workspace, tmp_path):
    out = tmp_path / "report"
    assert main(["report", str(workspace.folder), "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text(encoding="utf-8"))
    assert [c["case"] for c in report["cases"]] == ["calibrated", "plain"]
    assert report["overall"]["pairs"] == 14
    assert set(report["plots"]) == {"calibrated_agreement.png", "calibrated_offsets.png", "plain_agreement.png",
                                    "plain_offsets.png", "offsets_all.png"}
    for name in report["plots"]:
        with Image.open(out / name) as image:
            assert image.format == "PNG" and image.size[0] > 300
    markdown = (out / "report.md").read_text(encoding="utf-8")
    assert "| calibrated | 8 | 7 | 75.0% |" in markdown and "![offsets_all.png](offsets_all.png)" in markdown


def test_report_of_a_missing_workspace_is_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nothing"), "--out", str(tmp_path / "out")]) == 2
    assert "not a tiptrack workspace" in capsys.readouterr().err
