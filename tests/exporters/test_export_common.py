"""What every format shares: splits by patient, the manifest's checksums, the atomic
export folder, option checks and the zip download."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.metadata
import io
import json
import zipfile

import pytest

from annotations.errors import BadInputError, TiptrackError
from exporters import ExportOptions, export
from exporters.archive import write_zip, zip_folder
from exporters.common import SPLITS, assign_splits, parse_split_argument


def splits_of(result) -> dict[str, str]:
    data = json.loads((result.path / "splits.json").read_text())
    assignment = {}
    for split in SPLITS:
        for name in data[split]:
            assert name not in assignment, f"{name} is in two splits"
            assignment[name] = split
    return assignment


def test_splits_keep_each_patient_together_and_are_deterministic(many_cases, tmp_path):
    first = splits_of(export(many_cases, tmp_path / "one", "yolo", ExportOptions(seed=7)))
    again = splits_of(export(list(reversed(many_cases)), tmp_path / "two", "yolo", ExportOptions(seed=7)))
    assert first == again
    assert set(first) == {c.name for c in many_cases}
    # cases 8 and 9 are second runs of the patients of cases 0 and 1
    assert first["case_08"] == first["case_00"] and first["case_09"] == first["case_01"]
    # 8 patients at 0.7/0.15/0.15 -> 6/1/1 patients
    patients_per_split = {s: {int(n[-2:]) % 8 for n, split in first.items() if split == s} for s in SPLITS}
    assert [len(patients_per_split[s]) for s in SPLITS] == [6, 1, 1]


def test_splits_change_with_the_seed():
    groups = {f"case_{i}": f"patient_{i}" for i in range(20)}
    assignments = {json.dumps(assign_splits(groups, (0.7, 0.15, 0.15), seed), sort_keys=True) for seed in range(5)}
    assert len(assignments) > 1


def test_yolo_files_land_in_the_split_of_their_case(many_cases, tmp_path):
    result = export(many_cases, tmp_path / "out", "yolo", ExportOptions(seed=3))
    assignment = splits_of(result)
    for path in (result.path / "images").rglob("*.png"):
        case = path.stem.rsplit("_frame_", 1)[0]
        assert path.parent.name == assignment[case]
    manifest = result.manifest
    assert sum(manifest["splits"][s]["cases"] for s in SPLITS) == len(many_cases)


def test_manifest_lists_every_file_with_its_checksum(identified_case, tmp_path):
    result = export([identified_case], tmp_path / "out", "coco")
    manifest = json.loads((result.path / "manifest.json").read_text())
    on_disk = {p.relative_to(result.path).as_posix() for p in result.path.rglob("*") if p.is_file()}
    assert set(manifest["files"]) == on_disk - {"manifest.json"}
    for name, checksum in manifest["files"].items():
        assert hashlib.sha256((result.path / name).read_bytes()).hexdigest() == checksum
    assert manifest["version"] == importlib.metadata.version("tiptrack") and manifest["format"] == "coco"
    assert manifest["thresholds"] == {"max_center_mm": 0.6, "min_iou": 0.3}
    assert manifest["status_counts"] == {
        "adjudicated": 1, "confirmed": 1, "confirmed_absent": 1, "disagreement": 1,
        "second_reader": 1, "single_a": 1, "unlabeled": 1,
    }
    assert manifest["exported"] == {"box": 3, "absent": 1, "unconfirmed": 0}


@pytest.mark.parametrize("format_name", ["labelme", "got10k"])
def test_a_failing_export_leaves_no_folder(identified_case, many_cases, tmp_path, format_name):
    # Thresholds that JSON cannot hold make the export fail at its very end (the manifest),
    # after every image and label file of the other cases has been written.
    broken = dataclasses.replace(many_cases[0], thresholds={"max_center_mm": float("nan")})
    out = tmp_path / "exports" / "out"
    with pytest.raises(ValueError):
        export([identified_case, broken], out, format_name)
    assert not out.exists()
    assert list((tmp_path / "exports").iterdir()) == []  # no partial folder left behind either


def test_a_source_that_changed_after_import_is_bad_input(identified_case, tmp_path):
    changed = dataclasses.replace(identified_case, frames=identified_case.frames + 3)
    with pytest.raises(BadInputError, match="changed after import"):
        export([changed], tmp_path / "out", "got10k")
    assert not (tmp_path / "out").exists()


def test_a_missing_source_fails_with_the_path_and_writes_nothing(identified_case, tmp_path):
    missing = dataclasses.replace(identified_case, sequence_path=str(tmp_path / "gone.dcm"))
    with pytest.raises(BadInputError) as error:
        export([missing], tmp_path / "out", "labelme")
    assert "gone.dcm" in str(error.value)
    assert not (tmp_path / "out").exists()


def test_an_existing_export_is_refused_unless_overwrite(identified_case, tmp_path):
    out = tmp_path / "out"
    export([identified_case], out, "yolo")
    before = (out / "manifest.json").read_bytes()
    with pytest.raises(BadInputError, match="already exists"):
        export([identified_case], out, "coco")
    assert (out / "manifest.json").read_bytes() == before
    export([identified_case], out, "coco", ExportOptions(overwrite=True))
    assert (out / "annotations" / "train.json").is_file() and not (out / "data.yaml").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "sources"]


def test_an_empty_existing_folder_is_filled(identified_case, tmp_path):
    (tmp_path / "out").mkdir()
    export([identified_case], tmp_path / "out", "labelme")
    assert (tmp_path / "out" / "manifest.json").is_file()


def test_bad_options_are_bad_input(identified_case, tmp_path):
    with pytest.raises(BadInputError):
        ExportOptions(split_fractions=(0.5, 0.5, 0.5))
    with pytest.raises(BadInputError):  # NaN compares false with everything, so it once slipped through
        ExportOptions(split_fractions=parse_split_argument("nan,0,1"))
    with pytest.raises(BadInputError):
        parse_split_argument("0.7,0.3")
    with pytest.raises(BadInputError):
        export([identified_case], tmp_path / "out", "voc")
    with pytest.raises(BadInputError):
        export([], tmp_path / "out", "coco")
    assert parse_split_argument("0.8,0.1,0.1") == (0.8, 0.1, 0.1)


def test_zip_holds_the_export_byte_for_byte(identified_case, tmp_path):
    result = export([identified_case], tmp_path / "out", "got10k")
    data = zip_folder(result.path)
    assert zip_folder(result.path) == data  # no timestamps: the same folder gives the same zip
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        names = archive.namelist()
        files = [p for p in result.path.rglob("*") if p.is_file()]
        assert len(names) == len(files)
        for path in files:
            assert archive.read(f"out/{path.relative_to(result.path).as_posix()}") == path.read_bytes()
    written = write_zip(result.path, tmp_path / "download.zip")
    assert written.read_bytes() == data
    with pytest.raises(TiptrackError):
        zip_folder(tmp_path / "nothing")


def test_an_export_finished_meanwhile_by_someone_else_is_not_replaced(tmp_path):
    from exporters.common import _move_into_place

    out = tmp_path / "out"
    out.mkdir()
    (out / "theirs.txt").write_text("another export")
    mine = tmp_path / ".out.partial-x"
    mine.mkdir()
    (mine / "manifest.json").write_text("{}")
    with pytest.raises(BadInputError, match="appeared while exporting"):
        _move_into_place(mine, out, overwrite=False)
    assert (out / "theirs.txt").read_text() == "another export"


def test_an_unwritable_place_is_an_error_not_a_traceback(identified_case, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(BadInputError, match="not a folder"):
        export([identified_case], blocker, "yolo")
    with pytest.raises(BadInputError, match="cannot create the export folder"):
        export([identified_case], blocker / "inside" / "out", "yolo")
