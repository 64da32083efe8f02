"""``tiptrack track``: the contract's output and its errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from annotations.boxes import Box
from app.cli import main

FRAMES = 12
SIZE = 96


def blob_frames(folder, frames=FRAMES, size=SIZE):
    """PNG frames of a bright blob moving 1.5 px right and 1 px down per frame."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    rows, cols = np.mgrid[0:size, 0:size] + 0.5
    centers = []
    for index in range(frames):
        cx, cy = 30.0 + 1.5 * index, 30.0 + 1.0 * index
        image = 50 + rng.normal(0, 6, (size, size)) + 150 * np.exp(-((cols - cx) ** 2 + (rows - cy) ** 2) / 18.0)
        Image.fromarray(np.clip(image, 0, 255).astype(np.uint8)).save(folder / f"frame_{index:04d}.png")
        centers.append((cx, cy))
    return folder, centers


@pytest.fixture
def sequence(tmp_path):
    return blob_frames(tmp_path / "frames")


def box_text(center):
    return ",".join(str(v) for v in Box.from_center(*center, 12.0).as_list())


@pytest.mark.parametrize("start", [0, 4])
def test_track_writes_one_entry_per_frame_after_the_start(sequence, tmp_path, start):
    folder, centers = sequence
    out = tmp_path / "track.json"
    code = main(["track", str(folder), "--init", box_text(centers[start]), "--start-frame", str(start),
                 "--tracker", "ncc", "--json", str(out)])
    assert code == 0
    result = json.loads(out.read_text(encoding="utf-8"))
    assert set(result) == {"tracker", "fps", "frames"}
    assert result["tracker"] == "ncc"
    assert isinstance(result["fps"], float) and result["fps"] > 0
    assert [entry["frame"] for entry in result["frames"]] == list(range(start + 1, FRAMES))
    for entry in result["frames"]:
        assert set(entry) == {"frame", "box", "confidence", "latency_ms"}
        x1, y1, x2, y2 = entry["box"]
        assert x1 < x2 and y1 < y2
        assert 0.0 <= entry["confidence"] <= 1.0
        assert entry["latency_ms"] >= 0.0
        center = Box.from_list(entry["box"]).center
        assert np.hypot(center[0] - centers[entry["frame"]][0], center[1] - centers[entry["frame"]][1]) < 1.0


def test_track_from_the_last_frame_has_no_entries(sequence, tmp_path):
    folder, centers = sequence
    out = tmp_path / "track.json"
    assert main(["track", str(folder), "--init", box_text(centers[-1]), "--start-frame", str(FRAMES - 1),
                 "--tracker", "kcf", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["frames"] == []


@pytest.mark.parametrize("options, message", [
    (["--init", "10,10,5,20"], "--init"),
    (["--init", "1,2,3"], "--init"),
    (["--init", "500,500,520,520"], "outside"),
    (["--init", "20,20,32,32", "--start-frame", "12"], "--start-frame"),
    (["--init", "20,20,32,32", "--start-frame", "-1"], "--start-frame"),
    (["--init", "20,20,32,32", "--tracker", "nope"], "unknown tracker"),
    (["--init", "20,20,32,32", "--weights", "missing.pt"], "no such weights file"),
])
def test_bad_input_exits_2_with_one_line(sequence, tmp_path, capsys, options, message):
    folder, _ = sequence
    out = tmp_path / "track.json"
    code = main(["track", str(folder), "--json", str(out), "--tracker", "ncc", *options]
                if "--tracker" not in options else ["track", str(folder), "--json", str(out), *options])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tiptrack: error: ") and len(err.splitlines()) == 1
    assert message in err
    assert not out.exists()


def test_missing_sequence_is_bad_input(tmp_path, capsys):
    code = main(["track", str(tmp_path / "nowhere"), "--init", "1,1,13,13", "--tracker", "ncc",
                 "--json", str(tmp_path / "o.json")])
    assert code == 2
    assert "no such file or folder" in capsys.readouterr().err
