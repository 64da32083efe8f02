"""One realistic pipeline through real ``python -m app`` subprocesses, checked against
../shared/cli-contract.md: synth -> info -> reconcile -> import (twice) -> track ->
propose -> export (every format, with and without --deidentify) -> stream/listen.

Expected values come from the files themselves (pydicom headers, labelme's reader,
the synthetic ground truth, the reconcile output), never from constants.
"""

from __future__ import annotations

import csv
import json
import shutil
import signal
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pydicom
import pytest
from PIL import Image

from annotations.boxes import Box
from annotations.labelme_io import label_file_class
from annotations.reconciled import TRUSTED_STATES
from annotations.store import Workspace
from tests.e2e.cli_helpers import (
    REPO,
    SIAMESE_WEIGHTS,
    STATUSES,
    assert_box,
    is_number,
    read_json,
    tiptrack,
)
from tests.e2e.cli_readers import (
    check_reconcile_contract,
    exported_boxes,
    identifying_strings,
    labelme_box,
    leaks,
)
from tests.ports import free_port_pair

LabelFile = label_file_class()  # labelme's own reader (keeps PIL's image size limit in place)

CASES = 2
FRAMES = 20
SIZE = 256
SEED = 5
# The tracks below need a target a tracker can follow: seen through a matched window at a usable dose,
# without the table panning it away. The other families are drawn.
TRACKABLE = ("dose=normal,high", "window=matched", "lag=none", "pan=none")
INFO_KEYS = {"frames", "height", "width", "bits_stored", "modality", "pixel_spacing_mm", "spacing_source", "frame_time_ms"}
TRACK_FRAME_KEYS = {"frame", "box", "confidence", "latency_ms"}
STREAM_KEYS = {"frame", "t_capture", "t_publish", "box", "center", "confidence", "lost"}
FORMATS = ("labelme", "coco", "yolo", "got10k")


# --- the dataset and the workspace, built once through the CLI ------------------------
@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("pipeline")


@pytest.fixture(scope="module")
def dataset(root) -> Path:
    out = root / "synthetic"
    families = [argument for family in TRACKABLE for argument in ("--family", family)]
    done = tiptrack("synth", out, "--cases", CASES, "--frames", FRAMES, "--size", SIZE, "--seed", SEED, *families)
    assert "dataset.json" in done.stdout
    return out


@pytest.fixture(scope="module")
def cases(dataset) -> list[Path]:
    index = read_json(dataset / "dataset.json")
    return [dataset / entry["path"] for entry in index["cases"]]


@pytest.fixture(scope="module")
def identified_run(root, cases) -> dict:
    """The second case as a clinic hands it over: the run is named after the patient ID."""
    source = cases[1]
    header = pydicom.dcmread(source / "run.dcm", stop_before_pixels=True)
    folder = root / "incoming"
    folder.mkdir()
    sequence = folder / f"{header.PatientID}.dcm"
    shutil.copyfile(source / "run.dcm", sequence)
    return {"sequence": sequence, "a": source / "annotator_a", "b": source / "annotator_b", "case": str(header.PatientID),
            "header": header}


@pytest.fixture(scope="module")
def reconciled(root, cases) -> list[dict]:
    """``tiptrack reconcile`` of each case as synthesised."""
    results = []
    for index, case in enumerate(cases):
        out = root / f"reconcile_{index}.json"
        tiptrack("reconcile", case / "run.dcm", "--a", case / "annotator_a", "--b", case / "annotator_b", "--json", out)
        results.append(read_json(out))
    return results


@pytest.fixture(scope="module")
def workspace(root, cases, identified_run) -> Path:
    folder = root / "workspace"
    first = tiptrack("import", folder, "--sequence", cases[0] / "run.dcm", "--a", cases[0] / "annotator_a",
                     "--b", cases[0] / "annotator_b", "--case", "angio_000")
    second = tiptrack("import", folder, "--sequence", identified_run["sequence"], "--a", identified_run["a"],
                      "--b", identified_run["b"])  # no --case: named after the sequence file
    assert "angio_000" in first.stdout and identified_run["case"] in second.stdout
    return folder


def workspace_states(folder: Path) -> dict[str, list]:
    with Workspace.open(folder) as opened:
        return {case.name: opened.frame_states(case.name) for case in opened.cases()}


# --- synth and info -------------------------------------------------------------------
def test_synth_writes_dicom_frames_and_two_annotators(cases):
    assert len(cases) == CASES
    for case in cases:
        header = pydicom.dcmread(case / "run.dcm", stop_before_pixels=True)
        assert header.Modality == "XA" and int(header.NumberOfFrames) == FRAMES
        assert (int(header.Rows), int(header.Columns)) == (SIZE, SIZE)
        pngs = sorted((case / "frames").glob("*.png"))
        assert len(pngs) == FRAMES
        assert Image.open(pngs[0]).size == (SIZE, SIZE)
        for annotator in ("annotator_a", "annotator_b"):
            files = sorted((case / annotator).glob("*.json"))
            assert 0 < len(files) <= FRAMES
            labelme = LabelFile(str(files[0]))
            assert labelme.image_path.startswith("../frames/")
        truth = read_json(case / "ground_truth.json")
        assert len(truth["boxes"]) == FRAMES and len(truth["visible"]) == FRAMES


def _check_info_types(info: dict) -> None:
    assert set(info) == INFO_KEYS, f"info keys {sorted(info)} are not the contract's {sorted(INFO_KEYS)}"
    for key in ("frames", "height", "width", "bits_stored"):
        assert isinstance(info[key], int) and not isinstance(info[key], bool) and info[key] > 0, (key, info[key])
    assert info["modality"] is None or isinstance(info["modality"], str)
    assert info["pixel_spacing_mm"] is None or (isinstance(info["pixel_spacing_mm"], float) and info["pixel_spacing_mm"] > 0)
    assert (info["spacing_source"] is None) == (info["pixel_spacing_mm"] is None)
    assert info["spacing_source"] is None or isinstance(info["spacing_source"], str)
    assert info["frame_time_ms"] is None or (is_number(info["frame_time_ms"]) and info["frame_time_ms"] > 0)


def test_info_on_the_dicom_run(root, cases):
    sequence = cases[0] / "run.dcm"
    out = root / "info_dicom.json"
    tiptrack("info", sequence, "--json", out)
    info = read_json(out)
    _check_info_types(info)
    header = pydicom.dcmread(sequence, stop_before_pixels=True)
    assert info["frames"] == int(header.NumberOfFrames)
    assert (info["height"], info["width"]) == (int(header.Rows), int(header.Columns))
    assert info["bits_stored"] == int(header.BitsStored)
    assert info["modality"] == header.Modality
    # ImagerPixelSpacing corrected by EstimatedRadiographicMagnificationFactor where present.
    expected = float(header.ImagerPixelSpacing[0])
    if "EstimatedRadiographicMagnificationFactor" in header:
        expected /= float(header.EstimatedRadiographicMagnificationFactor)
        assert "EstimatedRadiographicMagnificationFactor" in info["spacing_source"]
    assert info["pixel_spacing_mm"] == pytest.approx(expected, rel=1e-4)
    assert "ImagerPixelSpacing" in info["spacing_source"]
    assert info["frame_time_ms"] == pytest.approx(float(header.FrameTime), abs=0.05)
    # Without --json the same JSON goes to stdout (an extra of this implementation).
    assert json.loads(tiptrack("info", sequence).stdout) == info


def test_info_on_the_frames_folder(root, cases):
    folder = cases[0] / "frames"
    out = root / "info_frames.json"
    tiptrack("info", folder, "--json", out)
    info = read_json(out)
    _check_info_types(info)
    first = np.asarray(Image.open(sorted(folder.glob("*.png"))[0]))
    assert info["frames"] == len(list(folder.glob("*.png")))
    assert (info["height"], info["width"]) == first.shape[:2]
    assert info["pixel_spacing_mm"] is None and info["spacing_source"] is None  # PNGs carry no calibration
    # The contract: spacing_source names "a value given with --pixel-spacing-mm".
    tiptrack("info", folder, "--json", out, "--pixel-spacing-mm", "0.3")
    given = read_json(out)
    _check_info_types(given)
    assert given["pixel_spacing_mm"] == pytest.approx(0.3)
    assert given["spacing_source"]


def test_a_folder_of_single_frame_dicoms_is_ordered_by_instance_number(root, cases):
    """The run split into single-frame files whose names sort in another order than InstanceNumber:
    info and track see the same sequence as in the multi-frame file."""
    source = cases[0] / "run.dcm"
    run = pydicom.dcmread(source)
    pixels = run.pixel_array
    folder = root / "dicom_folder"
    folder.mkdir()
    order = np.random.default_rng(0).permutation(len(pixels))
    for index in range(len(pixels)):
        single = run.copy()
        single.NumberOfFrames = 1
        single.InstanceNumber = index + 1
        single.SOPInstanceUID = pydicom.uid.generate_uid()
        single.file_meta.MediaStorageSOPInstanceUID = single.SOPInstanceUID
        single.PixelData = pixels[index].tobytes()
        single.save_as(folder / f"IM{order[index]:04d}.dcm", enforce_file_format=True)
    info_file, info_folder = root / "info_run.json", root / "info_folder.json"
    tiptrack("info", source, "--json", info_file)
    tiptrack("info", folder, "--json", info_folder)
    from_file, from_folder = read_json(info_file), read_json(info_folder)
    _check_info_types(from_folder)
    assert {k: from_folder[k] for k in ("frames", "height", "width", "bits_stored", "modality")} == \
        {k: from_file[k] for k in ("frames", "height", "width", "bits_stored", "modality")}
    assert from_folder["pixel_spacing_mm"] == pytest.approx(from_file["pixel_spacing_mm"])

    truth = read_json(cases[0] / "ground_truth.json")
    init = ",".join(f"{v:.2f}" for v in truth["boxes"][2])
    tracks = []
    for sequence in (source, folder):
        out = root / f"track_{sequence.name}.json"
        tiptrack("track", sequence, "--init", init, "--start-frame", 2, "--tracker", "ncc", "--json", out)
        tracks.append([(e["frame"], e["box"]) for e in read_json(out)["frames"]])
    assert tracks[0] == tracks[1], "the folder's frames are not the run's frames in InstanceNumber order"


@pytest.mark.parametrize("suffix, codec", [("mp4", "mp4v"), ("avi", "MJPG")])
def test_info_and_track_on_a_video(root, cases, suffix, codec):
    """The run's PNG frames as a video file at 15 fps: a SEQUENCE like any other."""
    import cv2

    frames = sorted((cases[0] / "frames").glob("*.png"))
    video = root / f"run.{suffix}"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*codec), 15, (SIZE, SIZE), isColor=False)
    for path in frames:
        writer.write(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))
    writer.release()
    out = root / f"info_{suffix}.json"
    tiptrack("info", video, "--json", out)
    info = read_json(out)
    _check_info_types(info)
    assert (info["frames"], info["height"], info["width"]) == (len(frames), SIZE, SIZE)
    assert info["frame_time_ms"] == pytest.approx(1000 / 15, abs=0.1)
    assert info["pixel_spacing_mm"] is None
    truth = read_json(cases[0] / "ground_truth.json")
    track = root / f"track_{suffix}.json"
    tiptrack("track", video, "--init", ",".join(f"{v:.2f}" for v in truth["boxes"][4]), "--start-frame", 4,
             "--tracker", "ncc", "--json", track)
    errors = _check_track(read_json(track), "ncc", 4, len(frames), truth)
    assert errors and statistics.median(errors) < 10.0, f"the tracker lost the tip in the {suffix}: {errors}"


REAL_DICOMS = ["rubo_pci_guidewire_17f.dcm", "XA-MONO2-8-12x-catheter.dcm", "vukicevic_phantom_IM6.dcm",
               "wg04_XA1_JPLL.dcm"]


@pytest.mark.parametrize("name", REAL_DICOMS)
def test_real_runs_through_info_and_track(real_xa_dir, root, name):
    """Real XA files (JPEG baseline, JPEG lossless, 10-bit): the contract's info, and a track of every later frame."""
    sequence = real_xa_dir / name
    if not sequence.exists():
        pytest.skip(f"{name} is not among the real samples")
    header = pydicom.dcmread(sequence, stop_before_pixels=True)
    out = root / f"info_{sequence.stem}.json"
    tiptrack("info", sequence, "--json", out)
    info = read_json(out)
    _check_info_types(info)
    assert info["frames"] == int(header.get("NumberOfFrames", 1) or 1)
    assert (info["height"], info["width"]) == (int(header.Rows), int(header.Columns))
    assert info["bits_stored"] == int(header.BitsStored)
    if "ImagerPixelSpacing" not in header and "PixelSpacing" not in header:
        assert info["pixel_spacing_mm"] is None
    center_x, center_y = info["width"] / 2, info["height"] / 2
    init = f"{center_x - 8},{center_y - 8},{center_x + 8},{center_y + 8}"
    track = root / f"track_{sequence.stem}.json"
    tiptrack("track", sequence, "--init", init, "--tracker", "ncc", "--json", track)
    _check_track(read_json(track), "ncc", 0, info["frames"])


# --- reconcile ------------------------------------------------------------------------
def test_reconcile_follows_the_contract(reconciled, cases):
    for result, case in zip(reconciled, cases):
        check_reconcile_contract(result, case, case / "annotator_a", case / "annotator_b")
        assert result["problems"] == []
    # The synthetic readers mostly agree: the protocol confirms some frames and rejects some.
    totals = {s: sum(r["summary"][s] for r in reconciled) for s in STATUSES}
    assert totals["confirmed"] > 0 and totals["disagreement"] + totals["single_a"] + totals["single_b"] > 0


def test_reconcile_without_calibration_uses_the_pixel_limit(root, cases):
    """PNG frames carry no spacing: distances stay in px, judged by --max-center-px."""
    case = cases[0]
    out = root / "reconcile_frames.json"
    tiptrack("reconcile", case / "frames", "--a", case / "annotator_a", "--b", case / "annotator_b", "--json", out,
             "--max-center-px", "2.5")
    result = read_json(out)
    assert result["pixel_spacing_mm"] is None
    assert result["thresholds"]["max_center_px"] == pytest.approx(2.5)
    check_reconcile_contract(result, case, case / "annotator_a", case / "annotator_b")


def _rewrite_labelme(path: Path, change) -> None:
    data = json.loads(path.read_text(encoding="utf-8"))
    change(data)
    path.write_text(json.dumps(data), encoding="utf-8")


@pytest.fixture(scope="module")
def edited_case(root, cases) -> dict:
    """A copy of case 0 in which the readers' files produce every status and two problems:
    frame 1 both say "no tip", frame 2 nobody looked, frame 3 only A, frame 4 only B,
    frame 5 B's file is not JSON, frame 6 A's file is for a different image size."""
    source = cases[0]
    folder = root / "edited"
    a_dir, b_dir = folder / "Ärztin_a", folder / "reader_b"  # non-ASCII folder: JSON must stay UTF-8
    shutil.copytree(source / "frames", folder / "frames")  # the images the LabelMe files point to
    shutil.copytree(source / "annotator_a", a_dir)
    shutil.copytree(source / "annotator_b", b_dir)
    for side in (a_dir, b_dir):
        for frame in (1, 3, 4, 11, 12, 13):  # frames the edits below need a boxed file in both folders
            path = side / f"frame_{frame:04d}.json"
            if not path.exists() or not labelme_box(path):
                shutil.copyfile(_any_with_box(side), path)
                _rewrite_labelme(path, lambda d, frame=frame: d.update(imagePath=f"../frames/frame_{frame:04d}.png"))
    for side in (a_dir, b_dir):
        _rewrite_labelme(side / "frame_0001.json", lambda d: d.update(shapes=[]))
        (side / "frame_0002.json").unlink(missing_ok=True)
    (b_dir / "frame_0003.json").unlink()
    (a_dir / "frame_0004.json").unlink()
    (b_dir / "frame_0005.json").write_text("{ this is not json", encoding="utf-8")
    _rewrite_labelme(a_dir / "frame_0006.json", lambda d: d.update(imageHeight=SIZE * 2, imageWidth=SIZE * 2))
    # Matched by the index in imagePath: A's file for frame 9 has a name without one.
    # Frame 11: A drew a second tip box far from the first; 12: B's box runs off the image;
    # 13: B's box is ten times the tip's size.
    _rewrite_labelme(a_dir / "frame_0011.json", lambda d: d["shapes"].append(
        dict(d["shapes"][0], points=[[x + 40.0, y + 40.0] for x, y in d["shapes"][0]["points"]])))
    _rewrite_labelme(b_dir / "frame_0012.json", lambda d: d["shapes"][0].update(
        points=[[SIZE - 6.0, SIZE - 6.0], [SIZE + 6.0, SIZE + 6.0]]))
    _rewrite_labelme(b_dir / "frame_0013.json", lambda d: d["shapes"][0].update(points=[[40.0, 40.0], [200.0, 200.0]]))
    renamed = {("a", 9): a_dir / "reading_nine.json"}
    (a_dir / "frame_0009.json").rename(renamed[("a", 9)])
    # Matched by the index in the file name: B's file for frame 10 points to an image named without one.
    shutil.copyfile(folder / "frames" / "frame_0010.png", folder / "frames" / "current.png")
    _rewrite_labelme(b_dir / "frame_0010.json", lambda d: d.update(imagePath="../frames/current.png"))
    return {"sequence": source / "run.dcm", "a": a_dir, "b": b_dir, "case": source, "renamed": renamed}


def _any_with_box(folder: Path) -> Path:
    for path in sorted(folder.glob("*.json")):
        if labelme_box(path):
            return path
    raise AssertionError(f"no LabelMe file with a tip box in {folder}")


def test_reconcile_reports_problems_and_every_status(root, edited_case):
    out = root / "reconcile_edited.json"
    done = tiptrack("reconcile", edited_case["sequence"], "--a", edited_case["a"], "--b", edited_case["b"], "--json", out,
                    "--max-center-mm", "0.9", "--min-iou", "0.35")
    result = read_json(out)  # read_json decodes strictly as UTF-8
    check_reconcile_contract(result, edited_case["case"], edited_case["a"], edited_case["b"], edited_case["renamed"])
    assert result["decisions"][9]["a"] is not None and result["decisions"][10]["b"] is not None
    assert result["thresholds"]["max_center_mm"] == pytest.approx(0.9)
    assert result["thresholds"]["min_iou"] == pytest.approx(0.35)
    statuses = {d["frame"]: d["status"] for d in result["decisions"]}
    assert statuses[1] == "confirmed_absent"
    assert statuses[2] == "unlabeled"
    assert statuses[3] == "single_a" and statuses[4] == "single_b"
    assert statuses[5] in ("single_a", "unlabeled")  # B's broken file is not used
    assert statuses[6] in ("single_b", "unlabeled")  # nor is A's file for another image size
    # Flags name every reason a reviewer should look.
    flags = {d["frame"]: " ".join(d["flags"]) for d in result["decisions"]}
    assert "several" in flags[11], flags[11]
    assert "outside" in flags[12], flags[12]
    assert "size" in flags[13] and statuses[13] == "disagreement", flags[13]
    assert "single" in flags[3] and "single" in flags[4]
    files = sorted(Path(p["file"]).as_posix() for p in result["problems"])
    assert len(files) == 2, result["problems"]
    assert any(f.endswith("reader_b/frame_0005.json") for f in files), files
    assert any(f.endswith("Ärztin_a/frame_0006.json") for f in files), files
    # Partial problems are also reported on stderr, and the job goes on (exit 0).
    warned = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(warned) >= 2 and any("frame_0005.json" in line for line in warned) and any("frame_0006.json" in line for line in warned)
    assert "Traceback" not in done.stderr


# --- import ---------------------------------------------------------------------------
def test_import_matches_reconcile_and_reimport_changes_nothing(workspace, cases, identified_run, reconciled):
    states = workspace_states(workspace)
    assert set(states) == {"angio_000", identified_run["case"]}
    for name, result in (("angio_000", reconciled[0]), (identified_run["case"], reconciled[1])):
        assert [s.frame for s in states[name]] == list(range(result["frames"]))
        assert [s.protocol_status for s in states[name]] == [d["status"] for d in result["decisions"]]
        for state, decision in zip(states[name], result["decisions"]):
            if decision["status"] == "confirmed":
                assert np.allclose(state.box.as_list(), decision["box"], atol=0.02)
    with Workspace.open(workspace) as opened:
        rows_before, audit_before = opened.row_counts(), len(opened.audit_log())
    again = tiptrack("import", workspace, "--sequence", cases[0] / "run.dcm", "--a", cases[0] / "annotator_a",
                     "--b", cases[0] / "annotator_b", "--case", "angio_000")
    assert "angio_000" in again.stdout
    tiptrack("import", workspace, "--sequence", identified_run["sequence"], "--a", identified_run["a"], "--b", identified_run["b"])
    with Workspace.open(workspace) as opened:
        assert opened.row_counts() == rows_before, "re-importing unchanged files must not add rows"
        assert len(opened.audit_log()) >= audit_before
    assert workspace_states(workspace) == states


def test_reimport_with_a_changed_file_keeps_the_review_decision(root, edited_case):
    folder = root / "workspace_edited"
    args = ("--sequence", edited_case["sequence"], "--a", edited_case["a"], "--b", edited_case["b"], "--case", "edited")
    tiptrack("import", folder, *args)
    with Workspace.open(folder) as opened:
        single = next(s for s in opened.frame_states("edited") if s.protocol_status == "single_a")
        opened.decide("edited", single.frame, "dr_review", "accept_a", reason="A is right")
        decided = opened.frame_state("edited", single.frame)
    assert decided.decided_by == "dr_review" and decided.box is not None
    # A's file for that frame changes (the reader moved the box by 3 px) and the case is imported again.
    moved = edited_case["a"] / f"frame_{single.frame:04d}.json"
    original = moved.read_bytes()
    try:
        _rewrite_labelme(moved, lambda d: [p.__setitem__(0, p[0] + 3.0) for s in d["shapes"] for p in s["points"]])
        done = tiptrack("import", folder, *args)
        assert "updated" in done.stdout or "changed" in done.stdout
        with Workspace.open(folder) as opened:
            after = opened.frame_state("edited", single.frame)
        assert after.decided_by == "dr_review" and after.box == decided.box, "the review decision must be kept"
        assert after.a.x1 == pytest.approx(decided.a.x1 + 3.0, abs=0.02), "the reading must be updated"
        assert after.needs_rereview
    finally:
        moved.write_bytes(original)


# --- track ----------------------------------------------------------------------------
def _check_track(result: dict, tracker: str, start: int, frames: int, truth: dict | None = None) -> list[float]:
    assert set(result) == {"tracker", "fps", "frames"}, sorted(result)
    assert result["tracker"] == tracker
    assert is_number(result["fps"]) and (result["fps"] > 0 or not result["frames"])
    assert [e["frame"] for e in result["frames"]] == list(range(start + 1, frames)), "one entry per frame after K, in order"
    errors = []
    for entry in result["frames"]:
        assert set(entry) == TRACK_FRAME_KEYS, sorted(entry)
        assert_box(entry["box"])
        assert is_number(entry["confidence"]) and 0.0 <= entry["confidence"] <= 1.0
        assert is_number(entry["latency_ms"]) and entry["latency_ms"] >= 0
        if truth is not None and truth["visible"][entry["frame"]]:
            errors.append(Box.from_list(entry["box"]).center_distance(Box.from_list(truth["boxes"][entry["frame"]])))
    return errors


@pytest.mark.parametrize("start", [0, 7])
def test_track_ncc_from_the_true_box(root, cases, start):
    case = cases[0]
    truth = read_json(case / "ground_truth.json")
    init = ",".join(f"{v:.2f}" for v in truth["boxes"][start])
    out = root / f"track_ncc_{start}.json"
    args = ["track", case / "run.dcm", "--init", init, "--tracker", "ncc", "--json", out]
    if start:
        args += ["--start-frame", start]
    tiptrack(*args)
    errors = _check_track(read_json(out), "ncc", start, FRAMES, truth)
    assert errors and statistics.median(errors) < 10.0, f"the tracker lost the tip: centre errors {errors}"


def test_track_default_is_siamese(root, cases):
    if not SIAMESE_WEIGHTS.exists():
        pytest.skip(f"no shipped siamese weights yet ({SIAMESE_WEIGHTS.relative_to(REPO)})")
    case = cases[0]
    truth = read_json(case / "ground_truth.json")
    out = root / "track_siamese.json"
    tiptrack("track", case / "run.dcm", "--init", ",".join(f"{v:.2f}" for v in truth["boxes"][3]), "--start-frame", 3,
             "--json", out)  # no --tracker: the default is siamese
    errors = _check_track(read_json(out), "siamese", 3, FRAMES, truth)
    assert errors and statistics.median(errors) < 10.0, f"the tracker lost the tip: centre errors {errors}"


# --- propose --------------------------------------------------------------------------
def _check_proposals(folder: Path, model_prefix: str) -> None:
    for name, states in workspace_states(folder).items():
        trusted = [s for s in states if s.status in TRUSTED_STATES and s.box is not None]
        if not trusted:
            continue
        for state in states:
            if state.status in TRUSTED_STATES:
                continue
            assert state.proposal is not None, f"{name} frame {state.frame}: untrusted frame without a proposal"
        proposals = [s for s in states if s.proposal is not None]
        assert proposals
        for state in proposals:
            assert 0.0 <= state.proposal.confidence <= 1.0
            assert state.proposal.model_version.startswith(model_prefix), state.proposal.model_version
            assert state.proposal.box.x1 < state.proposal.box.x2 and state.proposal.box.y1 < state.proposal.box.y2
            if state.status not in TRUSTED_STATES:
                assert state.box is None or state.source != "proposal", "a proposal is never a label until accepted"


def test_propose_with_ncc_stores_proposals(workspace):
    before = {name: [s.box for s in states] for name, states in workspace_states(workspace).items()}
    tiptrack("propose", workspace, "--tracker", "ncc")
    _check_proposals(workspace, "ncc")
    after = {name: [s.box for s in states] for name, states in workspace_states(workspace).items()}
    assert after == before, "proposals must not change any label"


def test_propose_one_case_with_the_default_tracker(workspace):
    if not SIAMESE_WEIGHTS.exists():
        pytest.skip(f"no shipped siamese weights yet ({SIAMESE_WEIGHTS.relative_to(REPO)})")
    tiptrack("propose", workspace, "--case", "angio_000")
    with Workspace.open(workspace) as opened:
        versions = {s.proposal.model_version for s in opened.frame_states("angio_000") if s.proposal is not None}
    assert versions and not any(v.startswith("ncc") for v in versions)


# --- export ---------------------------------------------------------------------------
def trusted_labels(folder: Path) -> dict[str, dict[int, Box | None]]:
    return {name: {s.frame: s.box for s in states if s.status in TRUSTED_STATES}
            for name, states in workspace_states(folder).items()}


@pytest.fixture(scope="module")
def proposed_workspace(workspace):
    """The workspace after proposals: export must still export only trusted labels."""
    if not any(s.proposal is not None for states in workspace_states(workspace).values() for s in states):
        tiptrack("propose", workspace, "--tracker", "ncc")
    return workspace


@pytest.mark.parametrize("deidentify", [False, True], ids=["plain", "deidentified"])
@pytest.mark.parametrize("fmt", FORMATS)
def test_export(root, proposed_workspace, identified_run, fmt, deidentify):
    out = root / f"export_{fmt}{'_deid' if deidentify else ''}"
    args = ["export", proposed_workspace, "--format", fmt, "--out", out] + (["--deidentify"] if deidentify else [])
    tiptrack(*args)
    assert out.is_dir()
    manifest = read_json(out / "manifest.json")
    assert manifest["format"] == fmt
    assert not [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}") or p.name.startswith(f"{out.name}.")], \
        "no temporary export folder left beside the export"

    labels = trusted_labels(proposed_workspace)
    expected = [box for case in labels.values() for box in case.values() if box is not None]
    found = exported_boxes(out, fmt, SIZE, FRAMES)
    assert len(found) == len(expected), f"{fmt}: {len(found)} boxes exported, {len(expected)} trusted labels"
    for _, _, box in found:
        assert any(np.allclose(box, e.as_list(), atol=0.05) for e in expected), f"{fmt}: exported box {box} is no trusted label"
    if fmt == "got10k":
        # GOT-10k keeps frame order: each sequence's boxes are the trusted labels at those very frames.
        by_sequence: dict[str, dict[int, list[float]]] = {}
        for sequence, frame, box in found:
            by_sequence.setdefault(sequence, {})[frame] = box
        for frames in by_sequence.values():
            matches = [name for name, case in labels.items()
                       if {f for f, b in case.items() if b is not None} == set(frames)
                       and all(np.allclose(case[f].as_list(), box, atol=0.05) for f, box in frames.items())]
            assert matches, f"a GOT-10k sequence's boxes are not one case's trusted labels at the same frames: {sorted(frames)}"

    secrets = identifying_strings(identified_run["header"])
    assert identified_run["case"] in secrets
    found_leaks = leaks(out, secrets)
    if deidentify:
        assert found_leaks == {}, f"--deidentify left identifying values: {found_leaks}"
        assert manifest["options"]["deidentify"] is True
    else:
        assert identified_run["case"] in found_leaks, "a plain export keeps the case name (the check must be able to fail)"


def test_exports_hold_decisions_for_every_frame(root, proposed_workspace):
    out = root / "export_coco_unconfirmed"
    tiptrack("export", proposed_workspace, "--format", "coco", "--out", out, "--include-unconfirmed")
    with (out / "decisions.csv").open(encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == CASES * FRAMES


# --- stream / listen ------------------------------------------------------------------
def test_stream_and_listen(cases):
    case = cases[0]
    truth = read_json(case / "ground_truth.json")
    port = free_port_pair()
    address = f"tcp://127.0.0.1:{port}"
    count = 8
    env_args = dict(cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, encoding="utf-8")
    listener = subprocess.Popen([sys.executable, "-u", "-m", "app", "listen", address, "--count", str(count),
                                 "--timeout", "60"], **env_args)
    streamer = subprocess.Popen([sys.executable, "-u", "-m", "app", "stream", str(case / "run.dcm"),
                                 "--init", ",".join(f"{v:.2f}" for v in truth["boxes"][0]), "--publish", address,
                                 "--tracker", "ncc", "--wait-subscriber", "60"], **env_args)  # replayed as fast as possible
    try:
        listened, listen_err = listener.communicate(timeout=120)
        streamed, stream_err = streamer.communicate(timeout=120)
    finally:
        for process in (listener, streamer):
            if process.poll() is None:
                process.kill()
                process.wait()
    assert streamer.returncode == 0, stream_err
    assert listener.returncode == 0, listen_err
    messages = [json.loads(line) for line in listened.splitlines() if line.strip()]
    assert len(messages) == count
    # The listener joined before streaming began and a file replayed as fast as possible drops nothing.
    assert [m["frame"] for m in messages] == list(range(count))
    for message in messages:
        assert set(message) == STREAM_KEYS, sorted(message)
        assert isinstance(message["frame"], int)
        assert_box(message["box"])
        x1, y1, x2, y2 = message["box"]
        assert message["center"] == pytest.approx([(x1 + x2) / 2, (y1 + y2) / 2], abs=0.01)
        assert 0.0 <= message["confidence"] <= 1.0
        assert isinstance(message["lost"], bool)
        assert is_number(message["t_capture"]) and message["t_capture"] <= message["t_publish"]
    summary = json.loads(streamed.strip().splitlines()[-1])
    assert summary["frames_published"] == FRAMES and summary["frames_dropped"] == 0


# --- serve / demo ---------------------------------------------------------------------
def _serve_until_interrupted(args: list[str]) -> tuple[int, str, str]:
    """Start a serving command, wait for its printed URL, fetch the page, interrupt it (Ctrl-C).
    Still serving a minute after Ctrl-C, it is aborted and the test fails with every thread's stack
    (``-X faulthandler`` writes them on SIGABRT): what the shutdown waited on."""
    process = subprocess.Popen([sys.executable, "-X", "faulthandler", "-u", "-m", "app", *args], cwd=REPO,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, encoding="utf-8")
    lines = []
    try:
        deadline = time.monotonic() + 120
        url = None
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            if line.startswith("tiptrack review UI: "):
                url = line.split(": ", 1)[1].strip()
        assert url, f"no URL printed: {''.join(lines)}"
        assert url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=30) as response:
            assert response.status == 200
            assert b"<html" in response.read().lower()
        process.send_signal(signal.SIGINT)
        try:
            out, err = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            process.send_signal(signal.SIGABRT)
            _, err = process.communicate(timeout=30)
            pytest.fail(f"still serving 60 s after Ctrl-C; its threads when aborted:\n{err[-8000:]}")
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return process.returncode, "".join(lines) + out, err


def test_serve_answers_and_stops_on_ctrl_c(workspace):
    code, _, err = _serve_until_interrupted(["serve", str(workspace), "--port", "0"])
    assert code == 0, err
    assert "Traceback" not in err


def test_demo_builds_once_and_serves(root):
    folder = root / "demo"
    code, _, err = _serve_until_interrupted(["demo", "--workspace", str(folder), "--cases", "1", "--frames", "4",
                                               "--port", "0"])
    assert code == 0, err
    with Workspace.open(folder) as opened:
        (case,) = opened.cases()
        assert len(opened.frame_states(case.name)) == 4


# --- deviations found by the contract tests, since fixed --------
def test_import_refuses_another_sequence_under_an_existing_case_name(root, cases):
    folder = root / "workspace_renamed"
    first, second = cases
    tiptrack("import", folder, "--sequence", first / "run.dcm", "--a", first / "annotator_a", "--b", first / "annotator_b",
             "--case", "patient_1")
    done = tiptrack("import", folder, "--sequence", second / "run.dcm", "--a", second / "annotator_a",
                    "--b", second / "annotator_b", "--case", "patient_1", expect=None)
    assert done.returncode == 2, f"exit {done.returncode}: {done.stdout}"


def test_a_decision_that_needs_rereview_is_not_exported_as_trusted(root, cases, edited_case):
    folder = root / "workspace_rereview"
    args = ("--sequence", edited_case["sequence"], "--a", edited_case["a"], "--b", edited_case["b"], "--case", "stale")
    tiptrack("import", folder, *args)
    with Workspace.open(folder) as opened:
        single = next(s for s in opened.frame_states("stale") if s.protocol_status == "single_a")
        opened.decide("stale", single.frame, "dr_review", "accept_a")
    moved = edited_case["a"] / f"frame_{single.frame:04d}.json"
    original = moved.read_bytes()
    try:
        _rewrite_labelme(moved, lambda d: [p.__setitem__(0, p[0] + 9.0) for s in d["shapes"] for p in s["points"]])
        tiptrack("import", folder, *args)
    finally:
        moved.write_bytes(original)
    with Workspace.open(folder) as opened:
        assert opened.frame_state("stale", single.frame).needs_rereview
    out = root / "export_rereview"
    tiptrack("export", folder, "--format", "coco", "--out", out)
    with (out / "decisions.csv").open(encoding="utf-8", newline="") as handle:
        row = next(r for r in csv.DictReader(handle) if int(r["frame"]) == single.frame)
    assert row["exported"] != "box", f"frame {single.frame} needs re-review but was exported as a label: {row}"
