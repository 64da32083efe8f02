"""``tiptrack export`` end to end: a case imported into a real workspace with
``tiptrack import`` from a pydicom-written DICOM and two LabelMe folders, one frame
adjudicated in the store, then exported; exit codes and error lines per the contract."""

from __future__ import annotations

import json

import pytest

from annotations.boxes import Box
from annotations.labelme_io import rectangle_shape, write_labelme_file
from annotations.store import Workspace
from app.cli import main
from tests.exporters.exporter_cases import HEIGHT, IDENTIFYING_STRINGS, PATIENT, WIDTH, frames_for, write_xa_dicom

CASE = f"Zyxwvut_{PATIENT['PatientID']}"


def annotate(folder, boxes: dict):
    for frame, box in boxes.items():
        shapes = [] if box is None else [rectangle_shape(box)]
        write_labelme_file(folder / f"frame_{frame:04d}.json", image_path=f"../frames/frame_{frame:04d}.png",
                           height=HEIGHT, width=WIDTH, shapes=shapes)


@pytest.fixture
def workspace(tmp_path):
    source = tmp_path / "Zyxwvut_Quentinius"
    dicom = write_xa_dicom(source / f"{PATIENT['PatientID']}_run.dcm", frames_for(1, 7), PATIENT)
    tip = Box(20.0, 20.0, 32.0, 32.0)
    annotate(source / "annotator_a", {0: tip, 1: Box(2.0, 2.0, 14.0, 14.0), 2: tip, 3: None})
    annotate(source / "annotator_b", {0: tip.translated(0.5, 0.5), 1: Box(40.0, 30.0, 52.0, 42.0), 3: None})
    folder = tmp_path / "workspace"
    assert main(["import", str(folder), "--sequence", str(dicom), "--a", str(source / "annotator_a"),
                 "--b", str(source / "annotator_b"), "--case", CASE]) == 0
    with Workspace.open(folder) as opened:
        states = {s.frame: s.status for s in opened.frame_states(CASE)}
        assert (states[0], states[1], states[2], states[3]) == ("confirmed", "disagreement", "single_a", "confirmed_absent")
        opened.decide(CASE, 1, "Pemberwick", "accept_b", reason="B sits on the tip")
    return folder


def coco_frames(out):
    data = json.loads((out / "annotations" / "train.json").read_text())
    frame_of_image = {image["id"]: image["frame_id"] for image in data["images"]}
    return sorted(frame_of_image.values()), {frame_of_image[a["image_id"]]: a for a in data["annotations"]}


def test_export_writes_the_trusted_labels(workspace, tmp_path, capsys):
    out = tmp_path / "export"
    assert main(["export", str(workspace), "--format", "coco", "--out", str(out), "--split", "1,0,0"]) == 0
    assert "exported 1 case(s) as coco" in capsys.readouterr().out
    images, annotations = coco_frames(out)
    assert images == [0, 1, 3]  # confirmed, adjudicated, confirmed absent; not the single reader's frame 2
    assert annotations[1]["status"] == "adjudicated" and annotations[1]["reviewer"] == "Pemberwick"
    assert annotations[1]["bbox"] == [40.0, 30.0, 12.0, 12.0]
    assert annotations[0]["bbox"] == pytest.approx([20.25, 20.25, 12.0, 12.0])

    wider = tmp_path / "wider"
    assert main(["export", str(workspace), "--format", "coco", "--out", str(wider), "--split", "1,0,0",
                 "--include-unconfirmed"]) == 0
    data = json.loads((wider / "annotations" / "train.json").read_text())
    by_frame = {image["frame_id"]: image for image in data["images"]}
    assert sorted(by_frame) == list(range(7))
    # The store's reconciled view gives an undecided frame no box, so it comes as an image with its status.
    assert by_frame[2]["status"] == "single_a" and by_frame[2]["trusted"] is False
    assert by_frame[1]["trusted"] is True and len(data["annotations"]) == 2


@pytest.mark.parametrize("format_name", ["labelme", "coco", "yolo", "got10k"])
def test_deidentified_export_from_the_workspace(workspace, tmp_path, format_name):
    out = tmp_path / "clean"
    archive = tmp_path / "clean.zip"
    assert main(["export", str(workspace), "--format", format_name, "--out", str(out), "--deidentify",
                 "--zip", str(archive)]) == 0
    everything = [(p.relative_to(tmp_path).as_posix(), p.read_bytes()) for p in out.rglob("*") if p.is_file()]
    everything.append(("clean.zip", archive.read_bytes()))
    for name, data in everything:
        for value in IDENTIFYING_STRINGS:
            assert value.lower() not in name.lower() and value.lower().encode() not in data.lower(), (name, value)


def test_errors_are_one_line_and_exit_2(workspace, tmp_path, capsys):
    out = tmp_path / "export"
    assert main(["export", str(workspace), "--format", "yolo", "--out", str(out)]) == 0
    capsys.readouterr()

    def fails(argv, expected):
        assert main(argv) == 2
        error = capsys.readouterr().err
        assert error.startswith("tiptrack: error: ") and error.count("\n") == 1 and expected in error, error

    fails(["export", str(workspace), "--format", "yolo", "--out", str(out)], "already exists")
    fails(["export", str(tmp_path / "nowhere"), "--format", "yolo", "--out", str(tmp_path / "x")], "not a tiptrack workspace")
    fails(["export", str(workspace), "--format", "yolo", "--out", str(tmp_path / "y"), "--split", "0.5,0.5"], "--split")
    assert not (tmp_path / "y").exists()
    assert main(["export", str(workspace), "--format", "yolo", "--out", str(out), "--overwrite"]) == 0


def test_an_unknown_format_is_a_usage_error(workspace, tmp_path, capsys):
    with pytest.raises(SystemExit) as stopped:
        main(["export", str(workspace), "--format", "voc", "--out", str(tmp_path / "x")])
    assert stopped.value.code == 2
    assert capsys.readouterr().err.startswith("tiptrack: error: argument --format")

