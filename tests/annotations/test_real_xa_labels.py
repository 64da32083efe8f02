"""The by-eye labels of the real X-ray runs (tests/data/real_xa): every file reads with tiptrack's
reader and with labelme's own, and belongs to a frame of its sequence in ../shared/real-xa.

The label files carry no image. The checks that need the frames (labelme's reader opens the
image a file names; the frame keys and sizes of the sequences) skip, with the reason, where
the samples are absent; the checks of the files themselves run everywhere."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import pytest
from labelme._label_file import LabelFile

from annotations.labelme_io import read_annotator_folder, read_labelme_file
from annotations.sequence import open_sequence

LABELS = Path(__file__).resolve().parents[1] / "data" / "real_xa"
TARGETS = json.loads((LABELS / "targets.json").read_text(encoding="utf-8"))["targets"]
BY_NAME = {target["name"]: target for target in TARGETS}
BOX_SIDE_PX = (8.0, 16.0)  # the readers' ~12 px box; anything far from it is a slip of the mouse


def label_files(target: dict) -> list[Path]:
    return sorted((LABELS / target["name"]).glob("*.json"))


@pytest.fixture(scope="module")
def sequences(real_xa_dir):
    """name -> (frame keys, display frames, height, width) of each target's sequence."""
    opened = {}
    for target in TARGETS:
        with open_sequence(real_xa_dir / target["source"]) as sequence:
            frames = [sequence.frame(index) for index in range(len(sequence))]
            keys = [sequence.frame_key(index) for index in range(len(sequence))]
            opened[target["name"]] = (keys, frames, sequence.height, sequence.width)
    return opened


def test_targets_list_every_label_folder_and_split_their_frames():
    folders = {path.name for path in LABELS.iterdir() if path.is_dir()}
    assert folders == set(BY_NAME)
    for target in TARGETS:
        visible, hidden = set(target["visible"]), set(target["not_visible"])
        assert not visible & hidden, target["name"]
        assert visible | hidden == set(range(target["frames"])), target["name"]
        assert set(target.get("hard", [])) <= visible, target["name"]
        assert [path.name for path in label_files(target)] == [f"frame_{frame:04d}.json" for frame in range(target["frames"])]


@pytest.mark.parametrize("name", sorted(BY_NAME))
def test_every_file_reads_with_tiptrack_reader_one_box_per_visible_frame(name):
    target = BY_NAME[name]
    size = target["height"], target["width"]
    folder = read_annotator_folder(LABELS / name, frames=target["frames"], height=size[0], width=size[1])
    assert folder.problems == []
    assert sorted(folder.readings) == list(range(target["frames"]))
    for frame, reading in folder.readings.items():
        if frame in target["visible"]:
            assert len(reading.boxes) == 1, f"{name} frame {frame}"
            box = reading.boxes[0]
            assert box.is_inside(size[1], size[0]), f"{name} frame {frame}: {box.as_list(1)}"
            assert BOX_SIDE_PX[0] <= box.width <= BOX_SIDE_PX[1] and BOX_SIDE_PX[0] <= box.height <= BOX_SIDE_PX[1]
        else:
            assert reading.boxes == (), f"{name} frame {frame} is marked not visible"
        assert reading.flags == ()


@pytest.mark.parametrize("name", sorted(BY_NAME))
def test_files_are_labels_only_and_say_how_they_were_decided(name):
    target = BY_NAME[name]
    for path in label_files(target):
        record = read_labelme_file(path, height=target["height"], width=target["width"])
        assert not record.has_image_data, path.name  # the images stay in ../shared/real-xa
        raw = json.loads(path.read_text(encoding="utf-8"))
        frame = int(path.stem.split("_")[-1])
        provenance = raw["tiptrack"]
        assert (provenance["case"], provenance["frame"]) == (name, frame)
        assert provenance["trusted"] and provenance["status"] == "adjudicated" and provenance["source"] == "reviewer"
        assert raw["flags"]["tip_not_visible"] == (frame not in target["visible"])


@pytest.mark.parametrize("name", sorted(BY_NAME))
def test_every_file_belongs_to_a_frame_of_its_sequence(sequences, name):
    target = BY_NAME[name]
    keys, frames, height, width = sequences[name]
    assert (len(frames), height, width) == (target["frames"], target["height"], target["width"])
    for path in label_files(target):
        raw = json.loads(path.read_text(encoding="utf-8"))
        frame = raw["tiptrack"]["frame"]
        assert raw["tiptrack"]["frame_key"] == keys[frame], f"{path.name} was labelled on another frame"
        assert (raw["imageHeight"], raw["imageWidth"]) == frames[frame].shape


@pytest.mark.parametrize("name", sorted(BY_NAME))
def test_labelme_reads_every_file_beside_its_frame_as_tiptrack_does(sequences, name, tmp_path):
    """labelme's reader opens the image a file names and checks its size: give it the frame."""
    target = BY_NAME[name]
    _keys, frames, height, width = sequences[name]
    for path in label_files(target):
        copy = tmp_path / path.name
        shutil.copyfile(path, copy)
        raw = json.loads(path.read_text(encoding="utf-8"))
        assert cv2.imwrite(str(tmp_path / raw["imagePath"]), frames[raw["tiptrack"]["frame"]])
        theirs = LabelFile(str(copy))
        ours = read_labelme_file(path, height=height, width=width)
        assert [(shape["label"], shape["shape_type"], shape["points"]) for shape in theirs.shapes] == [
            (shape.label, shape.shape_type, [list(point) for point in shape.points]) for shape in ours.shapes
        ]
        assert theirs.flags == raw["flags"]
