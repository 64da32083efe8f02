"""A command whose output cannot be written (a parent that is a file, a folder where a
file should go) ends with the contract's one-line error and exit 2, not a traceback."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from annotations.boxes import Box
from annotations.labelme_io import rectangle_shape, write_labelme_file
from app.cli import main


@pytest.fixture
def case(tmp_path) -> dict[str, Path]:
    frames = tmp_path / "frames"
    frames.mkdir()
    for frame in range(3):
        cv2.imwrite(str(frames / f"frame_{frame:04d}.png"), np.zeros((32, 32), np.uint8))
        for reader, shift in (("a", 0.0), ("b", 0.5)):  # two readers' files are never byte for byte the same
            write_labelme_file(tmp_path / reader / f"frame_{frame:04d}.json", image_path=f"../frames/frame_{frame:04d}.png",
                               height=32, width=32, shapes=[rectangle_shape(Box(10, 10, 16, 16).translated(shift, 0))])
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    return {"frames": frames, "a": tmp_path / "a", "b": tmp_path / "b", "file": blocker, "root": tmp_path}


def assert_one_error_line(capsys, where: Path) -> None:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("tiptrack: error: cannot "), err
    assert err.rstrip().endswith(f"({where})"), err


def test_info_and_reconcile_name_the_output_they_cannot_write(case, capsys):
    for out in (case["file"] / "info.json", case["frames"]):
        assert main(["info", str(case["frames"]), "--json", str(out)]) == 2
        assert_one_error_line(capsys, out)
    out = case["file"] / "decisions.json"
    assert main(["reconcile", str(case["frames"]), "--a", str(case["a"]), "--b", str(case["b"]), "--json", str(out)]) == 2
    assert_one_error_line(capsys, out)


def test_import_report_and_zip_name_the_place_they_cannot_write(case, capsys):
    workspace = case["root"] / "workspace"
    sources = ["--sequence", str(case["frames"]), "--a", str(case["a"]), "--b", str(case["b"])]
    assert main(["import", str(case["file"] / "workspace"), *sources]) == 2
    assert_one_error_line(capsys, case["file"] / "workspace")
    assert main(["import", str(workspace), *sources]) == 0
    capsys.readouterr()
    assert main(["report", str(workspace), "--out", str(case["file"])]) == 2
    assert_one_error_line(capsys, case["file"])
    archive = case["file"] / "export.zip"
    assert main(["export", str(workspace), "--format", "yolo", "--out", str(case["root"] / "export"), "--zip", str(archive)]) == 2
    assert_one_error_line(capsys, archive)
