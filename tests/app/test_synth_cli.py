"""``tiptrack synth`` end to end, as a separate process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def _synth(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "app", "synth", *args], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=300)


def test_synth_writes_the_layout_and_exits_0(tmp_path):
    out = tmp_path / "data"
    result = _synth(str(out), "--cases", "2", "--frames", "3", "--seed", "4", "--size", "128")
    assert result.returncode == 0, result.stderr
    progress = [line for line in result.stdout.splitlines() if line.startswith("[")]
    assert len(progress) == 2 and "case_000" in progress[0] and "case_001" in progress[1]
    index = json.loads((out / "dataset.json").read_text())
    assert [c["name"] for c in index["cases"]] == ["case_000", "case_001"]
    for name in ("case_000", "case_001"):
        case = out / name
        assert (case / "run.dcm").is_file() and (case / "ground_truth.json").is_file()
        assert sorted(p.name for p in (case / "frames").iterdir()) == [f"frame_{i:04d}.png" for i in range(3)]
        assert (case / "annotator_a").is_dir() and (case / "annotator_b").is_dir()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_same_seed_same_files(tmp_path):
    for name in ("one", "two"):
        assert _synth(str(tmp_path / name), "--cases", "1", "--frames", "2", "--seed", "8", "--size", "64",
                      "--look", "dsa").returncode == 0
    one, two = (tmp_path / n / "case_000" for n in ("one", "two"))
    assert (one / "run.dcm").read_bytes() == (two / "run.dcm").read_bytes()
    assert (one / "ground_truth.json").read_text() == (two / "ground_truth.json").read_text()


def test_families_are_pinned_or_excluded_from_the_command_line(tmp_path):
    out = tmp_path / "held_out"
    result = _synth(str(out), "--cases", "3", "--frames", "2", "--seed", "5", "--size", "64",
                    "--family", "target!=wire_tip,catheter_end", "--family", "contrast=dense")
    assert result.returncode == 0, result.stderr
    index = json.loads((out / "dataset.json").read_text())
    assert index["families"] == {"target": "!=catheter_end,wire_tip", "contrast": "dense"}
    assert [c["target"] for c in index["cases"]] == ["balloon_marker", "stent_marker", "microcatheter_tip"]
    for entry in index["cases"]:
        truth = json.loads((out / entry["path"] / "ground_truth.json").read_text())
        assert truth["families"]["contrast"] == "dense" and truth["target"] == entry["target"]


def test_bad_option_values_exit_2_with_one_line(tmp_path):
    for args in (["--look", "cine"], ["--cases", "0"], ["--frames", "many"], ["--size", "100"],
                 ["--family", "target=coil"], ["--family", "colour=red"], ["--family", "target"],
                 ["--family", "target=wire_tip", "--family", "target=catheter_end"],
                 ["--look", "dsa", "--family", "look=fluoro"]):
        result = _synth(str(tmp_path / "x"), *args)
        assert result.returncode == 2, args
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("tiptrack: error: "), result.stderr
        assert "Traceback" not in result.stderr


def test_unwritable_output_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = _synth(str(blocker), "--cases", "1", "--frames", "2", "--size", "64")
    assert result.returncode == 2
    assert result.stderr.startswith("tiptrack: error: ") and len(result.stderr.strip().splitlines()) == 1
