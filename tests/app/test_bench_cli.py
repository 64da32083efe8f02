"""``tiptrack bench`` on a tiny synthetic dataset written by ``tiptrack synth``."""

from __future__ import annotations

import json

import pytest
from PIL import Image

from app.cli import main

TRACKERS = ["ncc", "ncc+kalman", "kcf"]


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    data = tmp_path_factory.mktemp("synth")
    assert main(["synth", str(data), "--cases", "2", "--frames", "8", "--seed", "31", "--size", "256"]) == 0
    return data


def test_bench_writes_json_markdown_and_plots(tiny_dataset, tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", str(tiny_dataset), "--trackers", ",".join(TRACKERS), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    report = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    assert list(report["trackers"]) == TRACKERS
    assert [s["name"] for s in report["sequences"]] == ["case_000", "case_001"]
    spacing = {case: json.loads((tiny_dataset / case / "ground_truth.json").read_text())["pixel_spacing_mm"]
               for case in ("case_000", "case_001")}
    for name, entry in report["trackers"].items():
        px, mm = entry["center_error_px"], entry["center_error_mm"]
        assert 0.0 <= px["min"] <= px["mean"] <= px["max"] and px["std"] >= 0.0
        assert mm["mean"] > 0
        # The synthetic cases are calibrated: mm is px times each case's spacing.
        for case, per_case in entry["per_sequence"].items():
            assert per_case["center_error_mm"]["mean"] == pytest.approx(
                per_case["center_error_px"]["mean"] * spacing[case], abs=2e-4)
        assert 0.0 <= entry["iou"] <= 1.0 and 0.0 <= entry["failure_rate"] <= 1.0
        assert entry["fps"] > 0 and 0 < entry["latency_ms"]["p50"] <= entry["latency_ms"]["p95"]
        assert entry["frames_tracked"] == 14  # 7 updates in each of two 8-frame cases
        assert set(entry["per_sequence"]) == {"case_000", "case_001"}
    # NCC starts on the true box of a slowly moving tip: a few frames in, it is still close.
    assert report["trackers"]["ncc"]["center_error_px"]["min"] < 3.0
    markdown = (out / "bench.md").read_text(encoding="utf-8")
    for name in TRACKERS:
        assert f"| {name} |" in markdown and f"| {name} |" in printed
    for case in ("case_000", "case_001"):
        with Image.open(out / f"errors_{case}.png") as image:
            assert image.format == "PNG" and image.size[0] > 400


@pytest.mark.parametrize("options, message", [
    (["--trackers", "ncc,nope"], "unknown tracker"),
    (["--trackers", "ncc", "--weights", "missing.pt"], "no such weights file"),
])
def test_bench_bad_options_exit_2(tiny_dataset, tmp_path, capsys, options, message):
    assert main(["bench", str(tiny_dataset), "--out", str(tmp_path / "b"), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_bench_without_ground_truth_exits_2(tmp_path, capsys):
    assert main(["bench", str(tmp_path), "--trackers", "ncc", "--out", str(tmp_path / "b")]) == 2
    assert "no sequence with ground truth" in capsys.readouterr().err


def test_bench_reads_the_got10k_export_of_a_workspace(tiny_dataset, tmp_path, capsys):
    case = tiny_dataset / "case_000"
    workspace, export, out = tmp_path / "ws", tmp_path / "got10k", tmp_path / "bench"
    assert main(["import", str(workspace), "--sequence", str(case / "run.dcm"), "--a", str(case / "annotator_a"),
                 "--b", str(case / "annotator_b"), "--case", "c0"]) == 0
    assert main(["export", str(workspace), "--format", "got10k", "--out", str(export)]) == 0
    assert main(["bench", str(export), "--trackers", "ncc", "--out", str(out)]) == 0
    report = json.loads((out / "bench.json").read_text(encoding="utf-8"))
    (sequence,) = report["sequences"]
    assert sequence["name"].endswith("c0") and sequence["frames"] == 8
    truth = json.loads((case / "ground_truth.json").read_text())
    assert sequence["pixel_spacing_mm"] == pytest.approx(truth["pixel_spacing_mm"], abs=1e-4)
    # Only double-confirmed frames carry a box in the export: those are the ones scored.
    assert 0 < report["trackers"]["ncc"]["frames_scored"] <= 7


def test_bench_skips_a_sequence_where_the_tip_is_never_visible_and_refuses_a_set_of_them(tiny_dataset, tmp_path, capsys):
    import shutil

    data = tmp_path / "data"
    shutil.copytree(tiny_dataset, data)
    truth_path = data / "case_001" / "ground_truth.json"
    truth = json.loads(truth_path.read_text(encoding="utf-8"))
    truth["visible"] = [False] * len(truth["boxes"])
    truth_path.write_text(json.dumps(truth), encoding="utf-8")
    assert main(["bench", str(data), "--trackers", "ncc", "--out", str(tmp_path / "b")]) == 0
    assert "skipping case_001: the tip is visible in none of its frames" in capsys.readouterr().err
    report = json.loads((tmp_path / "b" / "bench.json").read_text(encoding="utf-8"))
    assert [s["name"] for s in report["sequences"]] == ["case_000"]
    shutil.rmtree(data / "case_000")
    assert main(["bench", str(data), "--trackers", "ncc", "--out", str(tmp_path / "c")]) == 2
    assert "no sequence has a frame where the tip is visible" in capsys.readouterr().err
