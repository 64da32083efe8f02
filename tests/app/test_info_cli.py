"""``tiptrack info`` as a user runs it: a subprocess, real files, the contract's keys."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pydicom
import pytest
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

REPO_ROOT = Path(__file__).resolve().parents[2]
CONTRACT_KEYS = ["frames", "height", "width", "bits_stored", "modality", "pixel_spacing_mm", "spacing_source",
                 "frame_time_ms"]


def tiptrack(*arguments):
    return subprocess.run([sys.executable, "-m", "app", *map(str, arguments)], cwd=REPO_ROOT,
                          capture_output=True, text=True, timeout=120)


def write_run(path: Path, frames: int = 5, **tags) -> Path:
    ds = Dataset()
    ds.file_meta = FileMetaDataset()
    ds.file_meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    ds.file_meta.MediaStorageSOPInstanceUID = generate_uid()
    ds.file_meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds.SOPClassUID = XRayAngiographicImageStorage
    ds.SOPInstanceUID = ds.file_meta.MediaStorageSOPInstanceUID
    ds.Modality = "XA"
    pixels = np.random.default_rng(0).integers(0, 4096, (frames, 64, 80), dtype=np.uint16)
    ds.set_pixel_data(pixels, photometric_interpretation="MONOCHROME2", bits_stored=12)
    for keyword, value in tags.items():
        setattr(ds, keyword, value)
    ds.save_as(path, enforce_file_format=True)
    return path


def test_info_writes_the_contract_json(tmp_path):
    run = write_run(tmp_path / "run.dcm", ImagerPixelSpacing=[0.3, 0.3], EstimatedRadiographicMagnificationFactor=1.2,
                    FrameTime=66.7)
    out = tmp_path / "out" / "info.json"
    result = tiptrack("info", run, "--json", out)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    summary = json.loads(out.read_text(encoding="utf-8"))
    assert list(summary) == CONTRACT_KEYS
    assert summary == {"frames": 5, "height": 64, "width": 80, "bits_stored": 12, "modality": "XA",
                       "pixel_spacing_mm": 0.25,
                       "spacing_source": "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor",
                       "frame_time_ms": 66.7}
    assert not [path for path in out.parent.iterdir() if path.name != "info.json"]  # no temporary left


def test_info_with_user_spacing_and_stdout(tmp_path):
    run = write_run(tmp_path / "run.dcm")
    result = tiptrack("info", run, "--pixel-spacing-mm", "0.2")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert (summary["pixel_spacing_mm"], summary["spacing_source"]) == (0.2, "--pixel-spacing-mm")
    assert summary["frame_time_ms"] is None


@pytest.mark.parametrize("case", ["missing", "garbage", "truncated", "empty_folder", "extension", "no_pixels",
                                  "video", "spacing"])
def test_bad_input_exits_2_with_one_line(tmp_path, case):
    target = tmp_path / "input.dcm"
    extra = []
    if case == "missing":
        target = tmp_path / "missing.dcm"
    elif case == "garbage":
        target.write_bytes(b"\x13garbage" * 200)
    elif case == "truncated":
        write_run(target, frames=8)
        target.write_bytes(target.read_bytes()[:-20000])
    elif case == "empty_folder":
        target = tmp_path / "frames"
        target.mkdir()
    elif case == "extension":
        target = tmp_path / "notes.docx"
        target.write_text("hello")
    elif case == "no_pixels":
        ds = pydicom.dcmread(write_run(target))
        del ds.PixelData
        ds.save_as(target)
    elif case == "video":
        target = tmp_path / "clip.mp4"
        target.write_bytes(b"not a video" * 300)
    elif case == "spacing":
        write_run(target)
        extra = ["--pixel-spacing-mm", "-1"]
    out = tmp_path / "info.json"
    result = tiptrack("info", target, "--json", out, *extra)
    assert result.returncode == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("tiptrack: error: ")
    where = "--pixel-spacing-mm" if case == "spacing" else str(target)
    assert lines[0].endswith(f"({where})"), lines[0]
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_help_describes_every_option():
    result = tiptrack("info", "--help")
    assert result.returncode == 0
    for option in ("SEQUENCE", "--json", "--pixel-spacing-mm"):
        assert option in result.stdout


def test_info_on_every_real_sample(real_xa_dir, tmp_path, capsys):
    from app.cli import main  # in-process: the subprocess path is covered above

    samples = sorted(real_xa_dir.glob("*.dcm")) + sorted((real_xa_dir / "vukicevic_clinical").iterdir())
    for sample in samples:
        out = tmp_path / f"{sample.name}.json"
        assert main(["info", str(sample), "--json", str(out)]) == 0, capsys.readouterr().err
        summary = json.loads(out.read_text())
        assert list(summary) == CONTRACT_KEYS
        assert summary["frames"] >= 1 and summary["height"] in (512, 1024)
