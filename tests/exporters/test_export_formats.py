"""Every format round-trips through its own reader: labelme's LabelFile, pycocotools,
YOLO label lines and GOT-10k's groundtruth.txt give back the boxes that went in."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from PIL import Image

from annotations.boxes import Box
from annotations.sequence import open_sequence
from exporters import ExportOptions, export
from exporters.got10k import read_groundtruth
from exporters.yolo import parse_label_line
from tests.exporters.exporter_cases import (
    FRAMES, HEIGHT, TRUSTED_ABSENT_FRAMES, TRUSTED_BOX_FRAMES, UNTRUSTED_BOX_FRAMES, UNTRUSTED_EMPTY_FRAMES, WIDTH,
)


def boxes_of(case, frames):
    return {f: case.labels[f].box for f in frames}


def assert_box_close(actual: Box, expected: Box, tolerance=1e-6):
    assert np.allclose(actual.as_list(), expected.as_list(), atol=tolerance), (actual, expected)


def test_labelme_files_read_back_through_labelme(identified_case, tmp_path):
    from labelme._label_file import LabelFile

    result = export([identified_case], tmp_path / "out", "labelme")
    folder = result.path / identified_case.name
    files = sorted(folder.glob("*.json"))
    assert [int(p.stem.split("_")[1]) for p in files] == sorted(TRUSTED_BOX_FRAMES + TRUSTED_ABSENT_FRAMES)
    with open_sequence(identified_case.sequence_path) as sequence:
        for path in files:
            frame = int(path.stem.split("_")[1])
            loaded = LabelFile(str(path))  # also checks the declared image size against the PNG
            assert loaded.other_data["tiptrack"]["status"] == identified_case.labels[frame].status
            image = np.asarray(Image.open(path.with_suffix(".png")))
            assert image.shape == (HEIGHT, WIDTH)
            assert np.array_equal(image, sequence.frame(frame))
            if frame in TRUSTED_BOX_FRAMES:
                (shape,) = loaded.shapes
                assert shape["label"] == "tip" and shape["shape_type"] == "rectangle"
                (x1, y1), (x2, y2) = shape["points"]
                assert_box_close(Box.from_corners(x1, y1, x2, y2), identified_case.labels[frame].box)
                assert loaded.flags == {"tip_not_visible": False, "unconfirmed": False}
            else:
                assert loaded.shapes == []
                assert loaded.flags["tip_not_visible"] is True


def test_labelme_include_unconfirmed_adds_the_rest_with_their_status(identified_case, tmp_path):
    from labelme._label_file import LabelFile

    result = export([identified_case], tmp_path / "out", "labelme", ExportOptions(include_unconfirmed=True))
    files = sorted((result.path / identified_case.name).glob("*.json"))
    assert len(files) == FRAMES
    single = LabelFile(str(result.path / identified_case.name / "frame_0003.json"))
    assert single.flags["unconfirmed"] is True
    assert single.other_data["tiptrack"]["status"] == "single_a"
    (x1, y1), (x2, y2) = single.shapes[0]["points"]
    assert_box_close(Box.from_corners(x1, y1, x2, y2), identified_case.labels[3].box)
    empty = LabelFile(str(result.path / identified_case.name / "frame_0004.json"))
    assert empty.shapes == [] and empty.flags == {"tip_not_visible": False, "unconfirmed": True}


def test_coco_loads_in_pycocotools_with_boxes_categories_and_videos(identified_case, tmp_path):
    from pycocotools.coco import COCO

    result = export([identified_case], tmp_path / "out", "coco", ExportOptions(split_fractions=(1.0, 0.0, 0.0)))
    coco = COCO(str(result.path / "annotations" / "train.json"))
    assert coco.loadCats(coco.getCatIds()) == [{"id": 1, "name": "tip", "supercategory": "guidewire"}]
    assert len(coco.getAnnIds()) == len(TRUSTED_BOX_FRAMES)
    assert len(coco.getImgIds()) == len(TRUSTED_BOX_FRAMES) + len(TRUSTED_ABSENT_FRAMES)
    (video,) = coco.dataset["videos"]
    assert video["pixel_spacing_mm"] == 0.25 and video["frame_time_ms"] == 66.7 and video["name"] == identified_case.name
    for image in coco.loadImgs(coco.getImgIds()):
        assert image["video_id"] == video["id"]
        assert (result.path / "images" / image["file_name"]).is_file()
        label = identified_case.labels[image["frame_id"]]
        assert image["status"] == label.status and image["trusted"]
        anns = coco.loadAnns(coco.getAnnIds(imgIds=[image["id"]]))
        if image["frame_id"] in TRUSTED_ABSENT_FRAMES:
            assert anns == []
            continue
        (ann,) = anns
        assert ann["category_id"] == 1 and ann["iscrowd"] == 0
        assert_box_close(Box.from_xywh(*ann["bbox"]), label.box)
        assert ann["area"] == pytest.approx(label.box.area)
        assert (ann["status"], ann["source"], ann["reviewer"]) == (label.status, label.source, label.reviewer)
    for split in ("val", "test"):  # empty splits still load
        assert COCO(str(result.path / "annotations" / f"{split}.json")).getAnnIds() == []


def test_coco_include_unconfirmed_marks_untrusted_annotations(identified_case, tmp_path):
    from pycocotools.coco import COCO

    result = export([identified_case], tmp_path / "out", "coco",
                    ExportOptions(include_unconfirmed=True, split_fractions=(1.0, 0.0, 0.0)))
    coco = COCO(str(result.path / "annotations" / "train.json"))
    assert len(coco.getImgIds()) == FRAMES
    anns = coco.loadAnns(coco.getAnnIds())
    assert len(anns) == len(TRUSTED_BOX_FRAMES + UNTRUSTED_BOX_FRAMES)
    untrusted = [a for a in anns if not a["trusted"]]
    assert [a["status"] for a in untrusted] == ["single_a"]


def test_yolo_lines_parse_back_to_the_same_boxes(identified_case, tmp_path):
    import yaml

    result = export([identified_case], tmp_path / "out", "yolo", ExportOptions(split_fractions=(1.0, 0.0, 0.0)))
    data = yaml.safe_load((result.path / "data.yaml").read_text())
    assert data["names"] == {0: "tip"} and data["path"] == str(result.path)
    assert (data["train"], data["val"], data["test"]) == ("images/train", "images/val", "images/test")
    labels = sorted((result.path / "labels" / "train").glob("*.txt"))
    assert len(labels) == len(TRUSTED_BOX_FRAMES) + len(TRUSTED_ABSENT_FRAMES)
    for path in labels:
        frame = int(path.stem.rsplit("_", 1)[1])
        assert (result.path / "images" / "train" / f"{path.stem}.png").is_file()
        lines = path.read_text().splitlines()
        if frame in TRUSTED_ABSENT_FRAMES:
            assert lines == []
            continue
        (line,) = lines
        class_id, box = parse_label_line(line, WIDTH, HEIGHT)
        assert class_id == 0
        assert_box_close(box, identified_case.labels[frame].box, tolerance=1e-4)


def test_got10k_groundtruth_reads_back_with_absence_and_all_frames(identified_case, tmp_path):
    result = export([identified_case], tmp_path / "out", "got10k", ExportOptions(split_fractions=(1.0, 0.0, 0.0)))
    folder = result.path / "train" / identified_case.name
    assert (result.path / "train" / "list.txt").read_text() == f"{identified_case.name}\n"
    assert sorted(p.name for p in folder.glob("*.png")) == [f"{i:08d}.png" for i in range(1, FRAMES + 1)]
    boxes = read_groundtruth(folder / "groundtruth.txt")
    absence = [int(v) for v in (folder / "absence.label").read_text().split()]
    cover = [int(v) for v in (folder / "cover.label").read_text().split()]
    status = (folder / "status.label").read_text().split()
    assert len(boxes) == len(absence) == len(cover) == len(status) == FRAMES
    for frame in range(FRAMES):
        label = identified_case.labels[frame]
        assert status[frame] == label.status
        if frame in TRUSTED_BOX_FRAMES:
            assert_box_close(boxes[frame], label.box, tolerance=1e-4)
            assert (absence[frame], cover[frame]) == (0, 8)
        else:
            assert boxes[frame] is None and cover[frame] == 0
            assert absence[frame] == (1 if frame in TRUSTED_ABSENT_FRAMES else 0)
    meta = (folder / "meta_info.ini").read_text().splitlines()
    assert meta[0] == "[METAINFO]" and meta[5] == "object_class: guidewire tip"
    assert "pixel_spacing_mm: 0.25" in meta and "frame_time_ms: 66.7" in meta and "resolution: (64, 48)" in meta


def test_got10k_include_unconfirmed_gives_the_untrusted_box(identified_case, tmp_path):
    result = export([identified_case], tmp_path / "out", "got10k",
                    ExportOptions(include_unconfirmed=True, split_fractions=(1.0, 0.0, 0.0)))
    boxes = read_groundtruth(result.path / "train" / identified_case.name / "groundtruth.txt")
    assert_box_close(boxes[3], identified_case.labels[3].box, tolerance=1e-4)
    assert all(boxes[f] is None for f in UNTRUSTED_EMPTY_FRAMES)


@pytest.mark.parametrize("format_name", ["labelme", "coco", "yolo", "got10k"])
def test_untrusted_frames_are_left_out_by_default_and_added_on_request(identified_case, tmp_path, format_name):
    def exported_frames(options, out):
        result = export([identified_case], tmp_path / out, format_name, options)
        with open(result.path / "decisions.csv", encoding="utf-8") as handle:
            rows = list(csv.DictReader(handle))
        assert [int(r["frame"]) for r in rows] == list(range(FRAMES))  # every decision, exported or not
        return {int(r["frame"]): r["exported"] for r in rows if r["exported"]}

    default = exported_frames(ExportOptions(), "default")
    assert set(default) == set(TRUSTED_BOX_FRAMES + TRUSTED_ABSENT_FRAMES)
    assert all(default[f] == "box" for f in TRUSTED_BOX_FRAMES) and default[2] == "absent"
    widened = exported_frames(ExportOptions(include_unconfirmed=True), "widened")
    assert widened[3] == "box"
    if format_name in ("labelme", "coco"):
        assert widened[4] == widened[6] == "unconfirmed"
    else:  # no place for a status: an image without a box would read as "no tip"
        assert 4 not in widened and 6 not in widened


def test_pngs_are_pixel_only(identified_case, tmp_path):
    result = export([identified_case], tmp_path / "out", "labelme")
    for path in result.path.rglob("*.png"):
        data = path.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        chunks, offset = [], 8
        while offset < len(data):
            length = int.from_bytes(data[offset : offset + 4], "big")
            chunks.append(data[offset + 4 : offset + 8])
            offset += 12 + length
        assert set(chunks) <= {b"IHDR", b"IDAT", b"IEND"}, chunks


def test_labelme_export_reads_back_as_an_annotator_folder(identified_case, tmp_path):
    # An export can be opened again by tiptrack itself, e.g. as a reference reader.
    from annotations.labelme_io import read_annotator_folder

    result = export([identified_case], tmp_path / "out", "labelme")
    folder = read_annotator_folder(result.path / identified_case.name, frames=FRAMES, height=HEIGHT, width=WIDTH)
    assert folder.problems == []
    assert sorted(folder.readings) == sorted(TRUSTED_BOX_FRAMES + TRUSTED_ABSENT_FRAMES)
    for frame in TRUSTED_BOX_FRAMES:
        assert_box_close(folder.readings[frame].box, identified_case.labels[frame].box)
    assert folder.readings[2].box is None


def test_got10k_export_reads_in_the_tracker_trainer(identified_case, tmp_path):
    data = pytest.importorskip("tracker.training.data", reason="the tracker's training data reader is not there yet")
    result = export([identified_case], tmp_path / "out", "got10k", ExportOptions(split_fractions=(1.0, 0.0, 0.0)))
    (sequence,) = data.read_got10k(result.path / "train")
    assert sequence.frames.shape == (FRAMES, HEIGHT, WIDTH)
    assert sequence.labelled() == list(TRUSTED_BOX_FRAMES)
    for frame in TRUSTED_BOX_FRAMES:
        assert_box_close(sequence.boxes[frame], identified_case.labels[frame].box, tolerance=1e-4)
