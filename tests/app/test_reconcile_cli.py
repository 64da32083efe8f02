"""``tiptrack reconcile`` against the contract, on real PNG frames and LabelMe files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.cli import main
from labelled_case import BOX, save_labelme, write_case

REPO_ROOT = Path(__file__).resolve().parents[2]
DECISION_KEYS = ["frame", "status", "box", "a", "b", "center_distance_px", "center_distance_mm", "iou", "flags"]


def reconcile(case, out, *options):
    return main(["reconcile", str(case["sequence"]), "--a", str(case["a"]), "--b", str(case["b"]), "--json", str(out), *options])


def test_output_follows_the_contract(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    assert reconcile(case, tmp_path / "out.json") == 0
    result = json.loads((tmp_path / "out.json").read_text(encoding="utf-8"))
    assert list(result) == ["frames", "pixel_spacing_mm", "thresholds", "decisions", "problems", "summary"]
    assert result["frames"] == 6 and result["pixel_spacing_mm"] is None
    assert result["thresholds"]["max_center_px"] == 3.5 and result["thresholds"]["min_iou"] == 0.3
    assert [d["frame"] for d in result["decisions"]] == list(range(6))
    assert all(list(d) == DECISION_KEYS for d in result["decisions"])
    statuses = [d["status"] for d in result["decisions"]]
    assert statuses == ["confirmed", "disagreement", "single_a", "single_b", "confirmed_absent", "unlabeled"]
    first = result["decisions"][0]
    assert first["box"] == [94.5, 94.5, 106.5, 106.5]
    assert first["a"] == BOX.as_list() and first["b"] == BOX.translated(1, 1).as_list()
    assert first["center_distance_px"] == pytest.approx(1.41) and first["center_distance_mm"] is None
    assert result["decisions"][1]["box"] is None and result["decisions"][1]["flags"] == ["disagreement"]
    assert result["decisions"][2]["flags"] == ["single_reader"]
    assert result["decisions"][5]["flags"] == ["no_reader"]
    assert result["problems"] == []
    assert result["summary"] == {"confirmed": 1, "disagreement": 1, "single_a": 1, "single_b": 1, "unlabeled": 1,
                                 "confirmed_absent": 1}
    assert "6 frames" in capsys.readouterr().out


def test_thresholds_and_spacing_options(tmp_path):
    case = write_case(tmp_path / "case")
    out = tmp_path / "out.json"
    assert reconcile(case, out, "--pixel-spacing-mm", "0.25", "--max-center-mm", "8", "--min-iou", "0") == 0
    result = json.loads(out.read_text())
    assert result["pixel_spacing_mm"] == 0.25
    assert result["thresholds"]["max_center_mm"] == 8.0 and result["thresholds"]["min_iou"] == 0.0
    assert result["decisions"][0]["center_distance_mm"] == pytest.approx(0.35)
    assert result["decisions"][1]["status"] == "confirmed"  # 30 px = 7.5 mm, now within 8 mm
    assert reconcile(case, out, "--max-center-px", "0.5") == 0
    assert json.loads(out.read_text())["decisions"][0]["status"] == "disagreement"


def test_label_option_picks_the_tip_shapes(tmp_path):
    case = write_case(tmp_path / "case")
    save_labelme(case["a"], 3, BOX, label="guidewire_tip")
    out = tmp_path / "out.json"
    assert reconcile(case, out) == 0
    assert json.loads(out.read_text())["decisions"][3]["status"] == "single_b"
    assert reconcile(case, out, "--label", "tip", "--label", "guidewire_tip") == 0
    assert json.loads(out.read_text())["decisions"][3]["status"] == "confirmed"


def test_a_broken_file_is_a_problem_and_the_job_goes_on(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    (case["b"] / "frame_0000.json").write_text("{not json", encoding="utf-8")
    save_labelme(case["b"], 2, BOX, height=480)
    out = tmp_path / "out.json"
    assert reconcile(case, out) == 0
    result = json.loads(out.read_text())
    files = [p["file"] for p in result["problems"]]
    assert files == ["annotator_b/frame_0000.json", "annotator_b/frame_0002.json"]
    assert "imageHeight 480 does not match the sequence (256)" in result["problems"][1]["message"]
    assert result["decisions"][0]["status"] == "single_a"
    assert result["decisions"][2]["flags"] == ["single_reader", "image_size_mismatch"]
    err = capsys.readouterr().err
    assert "annotator_b/frame_0000.json" in err and "imageHeight 480" in err


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    case = write_case(tmp_path / "case")
    command = [sys.executable, "-m", "app", "reconcile", str(case["sequence"]), "--a", str(tmp_path / "nope"),
               "--b", str(case["b"]), "--json", str(tmp_path / "out.json")]
    done = subprocess.run(command, capture_output=True, text=True, cwd=REPO_ROOT)
    assert done.returncode == 2
    assert done.stderr.startswith("tiptrack: error: annotator folder does not exist (")
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
    assert not (tmp_path / "out.json").exists()
    done = subprocess.run(command[:6] + [str(case["a"]), "--b", str(case["b"]), "--json", str(tmp_path / "o.json"),
                          "--min-iou", "2"], capture_output=True, text=True, cwd=REPO_ROOT)
    assert done.returncode == 2 and done.stderr.startswith("tiptrack: error: min_iou must be at most 1")
