"""The export says which readings came from where: the reader, and a LabelMe file or the browser,
per frame (decisions.csv, COCO through pycocotools, LabelMe through labelme's reader) and in sum
(manifest.json); de-identified, readers by pseudonym and no file names."""

from __future__ import annotations

import csv
import json

import pytest

from annotations.case_files import read_case_files
from annotations.roster import ADJUDICATOR, Role
from annotations.store import Workspace
from exporters import ExportOptions, export
from tests.app.labelled_case import BOX, write_case

CASE = "run1"


@pytest.fixture
def mixed_workspace(tmp_path):
    """Frames 0 and 1 read from both annotators' LabelMe files (0 agreed, 1 adjudicated); frame 2 A's file
    and B's browser reading; frame 3 both readings drawn in the browser; frames 4 and 5 nobody's."""
    case = write_case(tmp_path / "case", a_boxes={0: BOX, 1: BOX, 2: BOX}, b_boxes={0: BOX.translated(1, 0),
                                                                                    1: BOX.translated(30, 0)})
    folder = tmp_path / "ws"
    with Workspace.open(folder, create=True) as workspace:
        workspace.add_reviewer("Dr Ames", [Role("annotator_a", CASE)])
        workspace.add_reviewer("Dr Baker", [Role("annotator_b", CASE)])
        workspace.add_reviewer("Dr Chen", [Role(ADJUDICATOR)])
        workspace.import_files(CASE, read_case_files(case["sequence"], case["a"], case["b"]))
        workspace.save_reading(CASE, 2, "Dr Baker", "annotator_b", [BOX.translated(0.5, 0.5)])
        workspace.save_reading(CASE, 3, "Dr Ames", "annotator_a", [BOX.translated(40, 40)])
        workspace.save_reading(CASE, 3, "Dr Baker", "annotator_b", [BOX.translated(40.5, 40)])
        workspace.decide(CASE, 1, "Dr Chen", "accept_a")
        assert [s.status for s in workspace.frame_states(CASE)][:4] == ["confirmed", "adjudicated", "confirmed",
                                                                        "confirmed"]
        cases = workspace.reconciled_cases()
    return cases


FILE_A = {"reader": "Dr Ames", "from": "labelme", "file": "annotator_a/frame_0000.json"}
EXPECTED = {
    0: {"a": FILE_A, "b": {"reader": "Dr Baker", "from": "labelme", "file": "annotator_b/frame_0000.json"}},
    1: {"a": {**FILE_A, "file": "annotator_a/frame_0001.json"},
        "b": {"reader": "Dr Baker", "from": "labelme", "file": "annotator_b/frame_0001.json"}},
    2: {"a": {**FILE_A, "file": "annotator_a/frame_0002.json"}, "b": {"reader": "Dr Baker", "from": "browser"}},
    3: {"a": {"reader": "Dr Ames", "from": "browser"}, "b": {"reader": "Dr Baker", "from": "browser"}},
}


def test_coco_says_who_made_each_reading_and_how(mixed_workspace, tmp_path):
    from pycocotools.coco import COCO

    result = export(mixed_workspace, tmp_path / "coco", "coco", ExportOptions(split_fractions=(1.0, 0.0, 0.0)))
    coco = COCO(str(result.path / "annotations" / "train.json"))
    images = {image["frame_id"]: image for image in coco.loadImgs(coco.getImgIds())}
    assert sorted(images) == [0, 1, 2, 3]
    for frame, image in images.items():
        (annotation,) = coco.loadAnns(coco.getAnnIds(imgIds=[image["id"]]))
        assert annotation["readings"] == EXPECTED[frame] == image["readings"]
    assert coco.loadAnns(coco.getAnnIds(imgIds=[images[1]["id"]]))[0]["reviewer"] == "Dr Chen"

    manifest = json.loads((result.path / "manifest.json").read_text())
    assert manifest["readings"]["from"] == {"labelme": 5, "browser": 3}
    assert {(r["side"], r["reader"], r["from"], r["frames"]) for r in manifest["readings"]["readers"]} == {
        ("annotator_a", "Dr Ames", "labelme", 3), ("annotator_a", "Dr Ames", "browser", 1),
        ("annotator_b", "Dr Baker", "labelme", 2), ("annotator_b", "Dr Baker", "browser", 2),
    }
    with open(result.path / "decisions.csv", encoding="utf-8", newline="") as handle:
        rows = {int(row["frame"]): row for row in csv.DictReader(handle)}
    assert (rows[2]["reader_a"], rows[2]["reading_a_from"], rows[2]["reading_a_file"]) == \
           ("Dr Ames", "labelme", "annotator_a/frame_0002.json")
    assert (rows[2]["reader_b"], rows[2]["reading_b_from"], rows[2]["reading_b_file"]) == ("Dr Baker", "browser", "")
    assert rows[5]["reader_a"] == rows[5]["reading_b_from"] == "" and rows[5]["exported"] == ""


def test_labelme_files_carry_the_readings_behind_their_label(mixed_workspace, tmp_path):
    from labelme._label_file import LabelFile

    result = export(mixed_workspace, tmp_path / "labelme", "labelme")
    for frame, expected in EXPECTED.items():
        loaded = LabelFile(str(result.path / CASE / f"frame_{frame:04d}.json"))
        assert loaded.other_data["tiptrack"]["readings"] == expected
        assert loaded.other_data["tiptrack"]["trusted"] is True


def test_a_deidentified_export_names_readers_by_pseudonym_and_no_file(mixed_workspace, tmp_path):
    result = export(mixed_workspace, tmp_path / "deid", "coco",
                    ExportOptions(deidentify=True, split_fractions=(1.0, 0.0, 0.0), pseudonym_key="k"))
    dataset = json.loads((result.path / "annotations" / "train.json").read_text())
    origins = [image["readings"][side] for image in dataset["images"] for side in ("a", "b")]
    assert {origin["from"] for origin in origins} == {"labelme", "browser"}
    assert all(set(origin) == {"reader", "from"} and origin["reader"].startswith("reviewer_") for origin in origins)
    everything = "".join(path.read_text() for path in result.path.rglob("*") if path.suffix in (".json", ".csv"))
    assert "Dr Ames" not in everything and "Dr Baker" not in everything and "frame_0000.json" not in everything
