"""Independent readers of what tiptrack commands write: the reconcile JSON re-derived from
the LabelMe files (read with labelme's own reader), labels read back from each export
format with that format's reader, and the identifying values of a DICOM header."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pydicom
import pytest

from annotations.boxes import Box
from annotations.labelme_io import label_file_class
from tests.e2e.cli_helpers import STATUSES, assert_box, is_number, read_json

LabelFile = label_file_class()  # labelme's own reader (keeps PIL's image size limit in place)

DECISION_KEYS = {"frame", "status", "box", "a", "b", "center_distance_px", "center_distance_mm", "iou", "flags"}


def labelme_box(path: Path, label: str = "tip") -> list[Box]:
    """The tip boxes in a LabelMe file, read with labelme's own reader."""
    shapes = [s for s in LabelFile(str(path)).shapes if s["label"] == label]
    boxes = []
    for shape in shapes:
        xs = [p[0] for p in shape["points"]]
        ys = [p[1] for p in shape["points"]]
        boxes.append(Box(min(xs), min(ys), max(xs), max(ys)))
    return boxes


def check_reconcile_contract(result: dict, case: Path, a_dir: Path, b_dir: Path, renamed: dict | None = None) -> None:
    """Every key and type of the contract, and every decision re-derived from the LabelMe files
    (``renamed``: {(side, frame): file} for files not called frame_NNNN.json)."""
    renamed = renamed or {}
    assert set(result) == {"frames", "pixel_spacing_mm", "thresholds", "decisions", "problems", "summary"}, sorted(result)
    frames = result["frames"]
    header = pydicom.dcmread(case / "run.dcm", stop_before_pixels=True)
    assert frames == int(header.NumberOfFrames)
    height, width = int(header.Rows), int(header.Columns)
    spacing = result["pixel_spacing_mm"]
    assert spacing is None or (isinstance(spacing, float) and spacing > 0)
    thresholds = result["thresholds"]
    assert {"max_center_mm", "min_iou"} <= set(thresholds), thresholds
    assert is_number(thresholds["max_center_mm"]) and is_number(thresholds["min_iou"])
    assert set(result["summary"]) == set(STATUSES), result["summary"]
    assert all(isinstance(v, int) for v in result["summary"].values())
    assert sum(result["summary"].values()) == frames
    for problem in result["problems"]:
        assert set(problem) == {"file", "message"} and problem["file"] and problem["message"], problem

    decisions = result["decisions"]
    assert [d["frame"] for d in decisions] == list(range(frames)), "one decision per frame, in frame order"
    counted = {status: 0 for status in STATUSES}
    for decision in decisions:
        assert set(decision) == DECISION_KEYS, sorted(decision)
        status = decision["status"]
        assert status in STATUSES, status
        counted[status] += 1
        assert isinstance(decision["flags"], list) and all(isinstance(f, str) for f in decision["flags"])
        for side in ("a", "b"):
            if decision[side] is not None:
                assert_box(decision[side])
        if status == "confirmed":
            assert_box(decision["box"], height, width)
        else:
            assert decision["box"] is None, f"frame {decision['frame']}: box must be null unless confirmed"

        name = f"frame_{decision['frame']:04d}.json"
        file_a = renamed.get(("a", decision["frame"]), a_dir / name)
        file_b = renamed.get(("b", decision["frame"]), b_dir / name)
        usable_a = file_a.exists() and not _named(result, file_a.name, a_dir)
        usable_b = file_b.exists() and not _named(result, file_b.name, b_dir)
        boxes_a = labelme_box(file_a) if usable_a else []
        boxes_b = labelme_box(file_b) if usable_b else []
        if decision["a"] is not None:
            assert any(np.allclose(decision["a"], box.as_list(), atol=0.02) for box in boxes_a), (decision, boxes_a)
        if decision["b"] is not None:
            assert any(np.allclose(decision["b"], box.as_list(), atol=0.02) for box in boxes_b), (decision, boxes_b)

        if decision["a"] is not None and decision["b"] is not None:
            box_a, box_b = Box.from_list(decision["a"]), Box.from_list(decision["b"])
            distance_px = box_a.center_distance(box_b)
            assert decision["center_distance_px"] == pytest.approx(distance_px, abs=0.01)
            if spacing is None:
                assert decision["center_distance_mm"] is None
            else:
                assert decision["center_distance_mm"] == pytest.approx(distance_px * spacing, abs=0.01)
            assert decision["iou"] == pytest.approx(box_a.iou(box_b), abs=0.002)
            assert status in ("confirmed", "disagreement"), decision
            if spacing is None:
                agree_center = distance_px <= thresholds["max_center_px"] + 1e-6
            else:
                agree_center = distance_px * spacing <= thresholds["max_center_mm"] + 1e-6
            agree_iou = box_a.iou(box_b) >= thresholds["min_iou"] - 1e-6
            if status == "confirmed":
                assert agree_center and agree_iou, decision
                consensus = [(p + q) / 2 for p, q in zip(decision["a"], decision["b"])]
                assert np.allclose(decision["box"], consensus, atol=0.02), "consensus is the mean of the two boxes"
                assert "disagreement" not in decision["flags"]
            else:
                ratio = math.sqrt(max(box_a.area, box_b.area) / min(box_a.area, box_b.area))
                limit = thresholds.get("max_size_ratio")
                agree_size = limit is None or ratio <= limit + 1e-6
                assert not (agree_center and agree_iou and agree_size), f"frame {decision['frame']} agrees by every threshold"
                assert "disagreement" in decision["flags"]
        else:
            assert decision["center_distance_px"] is None and decision["center_distance_mm"] is None
            assert decision["iou"] is None
            if decision["a"] is not None:
                assert status == "single_a" and "single_reader" in decision["flags"]
            elif decision["b"] is not None:
                assert status == "single_b" and "single_reader" in decision["flags"]
            elif usable_a and usable_b:
                assert status == "confirmed_absent", decision
            else:
                assert status == "unlabeled", decision
    assert counted == result["summary"], (counted, result["summary"])


def _named(result: dict, name: str, folder: Path) -> bool:
    """Whether the output lists ``folder/name`` as a problem (a file that was not used)."""
    return any(Path(p["file"]).name == name and folder.name in p["file"] for p in result["problems"])


def identifying_strings(header) -> set[str]:
    """What the contract calls patient-identifying: names, IDs, birth dates, institution, physicians."""
    values = set()
    for keyword in ("PatientName", "PatientID", "PatientBirthDate", "InstitutionName", "InstitutionAddress",
                    "ReferringPhysicianName", "PerformingPhysicianName", "OperatorsName", "AccessionNumber",
                    "StudyID", "StudyInstanceUID", "SeriesInstanceUID", "SOPInstanceUID"):
        value = header.get(keyword)
        if value is None or not str(value).strip():
            continue
        text = str(value)
        values.add(text)
        if "^" in text:
            values.update(part for part in text.split("^") if len(part) >= 4)
    return values


def leaks(folder: Path, secrets: set[str]) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for path in folder.rglob("*"):
        relative = path.relative_to(folder).as_posix().lower()
        data = path.read_bytes().lower() if path.is_file() else b""
        for secret in secrets:
            if secret.lower() in relative or secret.lower().encode("utf-8") in data:
                found.setdefault(secret, set()).add(relative)
    return found


def exported_boxes(out: Path, fmt: str, size: int, frames: int) -> list[tuple[str, int | None, list[float]]]:
    """(file or sequence, frame or None, box [x1, y1, x2, y2]) for every label in an export, read with each
    format's own reader where one exists."""
    boxes = []
    if fmt == "labelme":
        for path in out.rglob("*.json"):
            if path.name in ("manifest.json", "splits.json"):
                continue
            labelme = LabelFile(str(path))
            for box in labelme_box(path):
                boxes.append((path.relative_to(out).as_posix(), None, box.as_list()))
            assert labelme.image_data, f"{path}: labelme cannot load the image it points to"
            raw = read_json(path)
            assert (raw["imageHeight"], raw["imageWidth"]) == (size, size)
    elif fmt == "coco":
        from pycocotools.coco import COCO

        for path in sorted((out / "annotations").glob("*.json")):
            coco = COCO(str(path))
            for annotation in coco.loadAnns(coco.getAnnIds()):
                image = coco.loadImgs(annotation["image_id"])[0]
                assert (out / "images" / image["file_name"]).exists() or (out / image["file_name"]).exists(), image
                boxes.append((image["file_name"], None, Box.from_xywh(*annotation["bbox"]).as_list()))
    elif fmt == "yolo":
        for path in (out / "labels").rglob("*.txt"):
            for line in path.read_text(encoding="utf-8").split("\n"):
                if not line.strip():
                    continue
                klass, cx, cy, w, h = line.split()
                assert klass == "0"
                values = [float(cx), float(cy), float(w), float(h)]
                assert all(0.0 <= v <= 1.0 for v in values), line
                box = Box.from_center(values[0] * size, values[1] * size, values[2] * size, values[3] * size)
                boxes.append((path.relative_to(out).as_posix(), None, box.as_list()))
    elif fmt == "got10k":
        for path in out.rglob("groundtruth.txt"):
            lines = path.read_text(encoding="utf-8").splitlines()
            assert len(lines) == frames, f"{path}: GOT-10k has one line per frame"
            absence = (path.parent / "absence.label").read_text().split()
            assert len(absence) == frames
            for index, line in enumerate(lines):
                x, y, w, h = (float(v) for v in line.split(","))
                if w > 0 and h > 0:
                    boxes.append((path.parent.name, index, Box.from_xywh(x, y, w, h).as_list()))
    return boxes
