"""Synthetic coronary runs: determinism, geometry of the truth, motion, and the files on disk
(DICOM read back with pydicom, LabelMe files with labelme's own reader)."""

from __future__ import annotations

import json

import numpy as np
import pydicom
import pytest
from labelme._label_file import LabelFile

from annotations.boxes import Box
from annotations.labelme_io import read_annotator_folder
from annotations.synthetic import generate_case, generate_dataset, simulate_annotators, write_case
from annotations.synthetic.devices import TO_CORNERS, Guidewire, draw_wire, resample
from annotations.synthetic.scene import build_scene


@pytest.fixture(scope="module")
def small_case():
    return generate_case(11, frames=12, size=256)


@pytest.fixture(scope="module")
def written_case(tmp_path_factory):
    case = generate_case(5, frames=40, size=256, look="fluoro")
    out = write_case(case, tmp_path_factory.mktemp("synthetic") / "case_000")
    return case, out


def test_same_seed_same_case_and_other_seed_other_case():
    first = generate_case(3, frames=4, size=128)
    again = generate_case(3, frames=4, size=128)
    other = generate_case(4, frames=4, size=128)
    assert np.array_equal(first.frames, again.frames)
    assert first.boxes == again.boxes and first.visible == again.visible and first.patient == again.patient
    assert not np.array_equal(first.frames, other.frames)
    assert first.patient["PatientName"] != other.patient["PatientName"]


def test_a_polyline_is_resampled_alike_whatever_the_last_bits_of_its_length():
    """Vessels grow in steps of exactly 2 px, so a path's length is a whole number of px up to
    rounding, and the rounding differs between machines (numpy's SIMD sin and cos). The count of
    samples must not follow it: one sample more changes how many random numbers the wire draws,
    and with them the whole run (seed 11443's tip lay 46 px apart on two machines)."""
    counts = set()
    for error in (-3e-5, -1e-6, 0.0, 1e-6, 3e-5):
        points = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 82.0 + error]])
        counts.add(len(resample(points, 1.0)))
    assert counts == {183}
    assert len(resample(np.array([[0.0, 0.0], [10.4, 0.0]]), 1.0)) == 11


def test_shapes_types_and_metadata(small_case):
    case = small_case
    assert case.frames.dtype == np.uint8 and case.frames.shape == (12, 256, 256)
    assert len(case.boxes) == len(case.visible) == 12
    assert all(isinstance(box, Box) for box in case.boxes)
    assert all(isinstance(v, bool) for v in case.visible)
    assert case.look in ("dsa", "fluoro")
    assert case.frame_time_ms in (66.7, 33.3)
    # 0.25-0.35 mm at 512 px, so twice that at 256 px.
    assert 0.5 <= case.pixel_spacing_mm <= 0.7
    for key in ("PatientName", "PatientID", "PatientBirthDate", "InstitutionName", "ReferringPhysicianName",
                "PerformingPhysicianName", "OperatorsName", "AccessionNumber", "StudyID"):
        assert len(case.patient[key]) >= 5
    assert float(case.frames.std()) > 5  # not blank


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_boxes_inside_image_sized_like_readers_draw_them_and_around_the_tip(seed):
    case = generate_case(seed, frames=15, size=512)
    for box, tip in zip(case.boxes, case.tip_points):
        assert box.is_inside(512, 512)
        assert 9.0 <= box.width <= 15.0 and 9.0 <= box.height <= 15.0
        assert box.x1 <= tip[0] <= box.x2 and box.y1 <= tip[1] <= box.y2


def test_the_wire_is_drawn_where_the_truth_says():
    """In visible frames the box holds the dark coil: darker than the ring around it."""
    darker = []
    for seed in (0, 1, 2, 3):
        case = generate_case(seed, frames=10, size=256)
        for image, box, seen in zip(case.frames.astype(float), case.boxes, case.visible):
            if not seen:
                continue
            cx, cy = (int(v) for v in box.center)
            inner = image[cy - 2:cy + 3, cx - 2:cx + 3].min()
            ring = np.median(image[max(cy - 12, 0):cy + 13, max(cx - 12, 0):cx + 13])
            darker.append(inner < ring - 3)
    assert len(darker) >= 20 and np.mean(darker) > 0.8


def test_tip_motion_is_that_of_a_coronary_run():
    """Real runs: ~9 px per frame on average, up to ~22 px (512 px, 15 fps)."""
    means, maxima = [], []
    for seed in range(4):
        scene = build_scene(seed, 90, 512, frame_time_ms=66.7)
        step = np.hypot(*np.diff(scene.tip_trajectory(), axis=0).T)
        means.append(step.mean())
        maxima.append(step.max())
    assert 4.0 <= np.mean(means) <= 14.0
    assert all(m >= 2.0 for m in means)
    assert max(maxima) >= 15.0 and max(maxima) <= 45.0


def test_tip_motion_beats_with_the_heart():
    """The tip's velocity spectrum peaks at the heart rate (1-1.3 Hz), not at breathing."""
    for seed in range(4):
        scene = build_scene(seed, 90, 512, frame_time_ms=66.7)
        velocity = np.diff(scene.tip_trajectory(), axis=0)
        power = sum(np.abs(np.fft.rfft(velocity[:, k] * np.hanning(len(velocity)))) ** 2 for k in range(2))
        frequencies = np.fft.rfftfreq(len(velocity), d=0.0667)
        peak = frequencies[1 + int(np.argmax(power[1:]))]
        assert 0.8 <= peak <= 1.5, (seed, peak)


def test_rendered_tip_follows_the_scene_trajectory():
    case = generate_case(7, frames=6, size=256, frame_time_ms=66.7)
    scene = build_scene(7, 6, 256, frame_time_ms=66.7)
    assert np.allclose(case.tip_points, scene.tip_trajectory() + TO_CORNERS, atol=1e-3)
    # the labels of before stop 37, which make weights' first two steps train on (train.label_offset_px), bit for bit
    legacy = generate_case(7, frames=6, size=256, frame_time_ms=66.7, label_offset_px=TO_CORNERS)
    assert np.array_equal(legacy.frames, case.frames)
    assert np.array_equal(legacy.tip_points, scene.tip_trajectory().astype(np.float32))
    for old, new in zip(legacy.boxes, case.boxes):
        assert np.allclose(old.translated(TO_CORNERS, TO_CORNERS).as_list(), new.as_list(), atol=1e-4)


def _centroid(layer: np.ndarray) -> np.ndarray:
    """The intensity centroid in pixel-corner coordinates: pixel (i, j) spans [i, i + 1) x [j, j + 1)."""
    rows, cols = np.indices(layer.shape)
    weight = layer.astype(np.float64)
    return np.array([((cols + 0.5) * weight).sum(), ((rows + 0.5) * weight).sum()]) / weight.sum()


@pytest.mark.parametrize("start, end", [((20.0, 50.3), (100.0, 50.3)), ((40.7, 10.0), (40.7, 90.0)),
                                        ((20.2, 20.0), (90.2, 90.0))])
def test_a_label_made_from_a_drawn_point_lies_on_it_in_corner_coordinates(start, end):
    """The labels, boxes and crops count pixel i as [i, i + 1); cv2 draws point p on pixel index p.
    A wire drawn through points must be centred on those points plus TO_CORNERS: the labels of the
    stops before 37 lay half a pixel up and left of the drawn tip."""
    points = resample(np.array([start, end], np.float32), 1.0)
    wire = Guidewire(path=points, along=np.arange(len(points), dtype=np.float32), tip_segment=1e6,
                     shaft_width=1.0, tip_width=3.0, shaft_density=0.2, tip_density=0.5)
    layer = draw_wire(np.zeros((128, 128), np.uint8), wire, points)
    drawn = _centroid(layer)
    middle = (points[0] + points[-1]) / 2
    assert np.allclose(drawn, middle + TO_CORNERS, atol=0.1), (drawn, middle)
    assert not np.allclose(drawn, middle, atol=0.3)


def test_both_looks_and_a_dsa_background_is_flat():
    dsa = generate_case(2, frames=3, size=128, look="dsa")
    fluoro = generate_case(2, frames=3, size=128, look="fluoro")
    assert dsa.look == "dsa" and fluoro.look == "fluoro"
    # Subtraction removes the anatomy: the field's grey levels spread less than in fluoroscopy.
    inside = lambda image: image[32:96, 32:96].astype(float)  # noqa: E731
    assert np.percentile(inside(dsa.frames[0]), 75) - np.percentile(inside(dsa.frames[0]), 25) < \
        np.percentile(inside(fluoro.frames[0]), 75) - np.percentile(inside(fluoro.frames[0]), 25) + 10


def test_some_frames_are_hard_to_see_and_say_why():
    reasons = set()
    hidden = 0
    for seed in range(12):
        scene_case = generate_case(seed, frames=20, size=128)
        hidden += scene_case.visible.count(False)
        reasons.update(r for r in scene_case.hidden_reasons if r)
        for seen, reason in zip(scene_case.visible, scene_case.hidden_reasons):
            assert (reason is None) == seen
    assert hidden > 0 and reasons


def test_the_cover_over_the_tip_is_what_hides_it():
    """``tip_cover`` is the density over the tip as a share of the coil's: the thresholds that
    hide the tip (a vessel at least as dense as the coil, the catheter 1.2 times) bound it where
    the tip is seen, and a tip hidden by dense contrast lies under a dense band."""
    covered_and_seen = 0
    for seed in (10003, 10013, 10021):
        case = generate_case(seed, frames=30, size=512)
        assert case.tip_cover.shape == (30,) and (case.tip_cover >= 0).all()
        for seen, reason, cover in zip(case.visible, case.hidden_reasons, case.tip_cover):
            if seen:
                assert cover <= 1.2 + 1e-6
                covered_and_seen += cover >= 0.5
            elif reason == "dense_contrast":
                assert cover > 0.6
            elif reason == "outside_field":
                assert cover == 0.0
    assert covered_and_seen > 0  # visible tips under a band exist: what training may draw more of


def test_annotators_jitter_miss_and_err_as_recorded(small_case):
    readings, events = simulate_annotators(small_case, seed=1, miss_rate=0.2, gross_rate=0.2)
    assert set(readings) == {"a", "b"}
    kinds = {event.kind for event in events}
    assert kinds == {"missed", "gross_error"}
    flagged = {(event.frame, event.annotator) for event in events}
    for name, reading in readings.items():
        for frame, truth in enumerate(small_case.boxes):
            if (frame, name) not in flagged:
                assert reading.boxes[frame].center_distance(truth) < 4.0
    for event in events:
        reading = readings[event.annotator]
        if event.kind == "missed":
            assert event.frame not in reading.boxes
        else:
            box = reading.boxes[event.frame]
            truth = small_case.boxes[event.frame]
            assert event.details["error"] in ("wrong_structure", "far_off", "wrong_size")
            if event.details["error"] == "wrong_size":
                assert max(box.width / truth.width, truth.width / box.width) > 2.0
            else:
                assert box.center_distance(truth) > 20.0


def test_default_error_rates_are_a_few_percent():
    case = generate_case(8, frames=60, size=128)
    counts = {"missed": 0, "gross_error": 0}
    for seed in range(10):
        _, events = simulate_annotators(case, seed=seed)
        for event in events:
            counts[event.kind] += 1
    readings_total = 10 * 2 * 60
    assert 0.005 < counts["gross_error"] / readings_total < 0.06
    assert 0.005 < counts["missed"] / readings_total < 0.12


def test_dicom_reads_back_with_frames_spacing_and_identifiers(written_case):
    case, out = written_case
    ds = pydicom.dcmread(out / "run.dcm")
    assert ds.SOPClassUID == pydicom.uid.XRayAngiographicImageStorage
    assert ds.Modality == "XA" and int(ds.NumberOfFrames) == 40 and ds.PhotometricInterpretation == "MONOCHROME2"
    assert np.array_equal(ds.pixel_array, case.frames)
    corrected = float(ds.ImagerPixelSpacing[0]) / float(ds.EstimatedRadiographicMagnificationFactor)
    assert corrected == pytest.approx(case.pixel_spacing_mm, rel=1e-4)
    assert float(ds.FrameTime) == pytest.approx(case.frame_time_ms)
    assert str(ds.PatientName) == case.patient["PatientName"] and ds.PatientID == case.patient["PatientID"]
    assert ds.InstitutionName == case.patient["InstitutionName"]
    assert ds.StudyDate == case.patient["StudyDate"]
    again = write_case(case, out.parent / "again")
    assert pydicom.dcmread(again / "run.dcm").SOPInstanceUID == ds.SOPInstanceUID  # seeded UIDs


def test_sequence_loader_reads_the_calibration(written_case):
    from annotations.sequence import open_sequence

    case, out = written_case
    with open_sequence(out / "run.dcm") as sequence:
        assert len(sequence) == 40 and sequence.modality == "XA"
        assert sequence.pixel_spacing_mm == pytest.approx(case.pixel_spacing_mm, rel=1e-4)
        assert "EstimatedRadiographicMagnificationFactor" in sequence.spacing_source
        assert np.array_equal(sequence.frame(7), case.frames[7])


def test_labelme_files_load_with_labelme_and_match_the_recorded_events(written_case):
    case, out = written_case
    truth = json.loads((out / "ground_truth.json").read_text())
    assert truth["boxes"] == [box.as_list(3) for box in case.boxes]
    assert truth["visible"] == case.visible and truth["look"] == "fluoro"
    events = {(e["frame"], e["annotator"]): e for e in truth["annotator_events"]}
    assert len(list((out / "frames").glob("frame_*.png"))) == 40
    for name in ("a", "b"):
        for frame in range(40):
            path = out / f"annotator_{name}" / f"frame_{frame:04d}.json"
            event = events.get((frame, name))
            if event and event["kind"] == "missed" and event["details"]["representation"] == "no_file":
                assert not path.exists()
                continue
            label_file = LabelFile(str(path))
            assert label_file.image_path == f"../frames/frame_{frame:04d}.png"
            tips = [s for s in label_file.shapes if s["label"] == "tip"]
            if event and event["kind"] == "missed":
                assert tips == []
                continue
            assert len(tips) == 1 and tips[0]["shape_type"] == "rectangle"
            box = Box.from_corners(*tips[0]["points"][0], *tips[0]["points"][1])
            distance = box.center_distance(case.boxes[frame])
            if event and event["details"]["error"] != "wrong_size":
                assert distance > 20.0
            elif not event:
                assert distance < 4.0


def test_project_reader_agrees_with_the_files(written_case):
    case, out = written_case
    truth = json.loads((out / "ground_truth.json").read_text())
    folder = read_annotator_folder(out / "annotator_a", frames=40, height=256, width=256)
    assert folder.problems == []
    missed = {e["frame"] for e in truth["annotator_events"] if e["annotator"] == "a" and e["kind"] == "missed"}
    for frame in range(40):
        reading = folder.readings.get(frame)
        assert (reading is None or reading.boxes == ()) == (frame in missed)


def test_dataset_has_both_looks_distinct_seeds_and_an_index(tmp_path):
    index = generate_dataset(tmp_path / "ds", cases=2, frames=3, seed=9, size=128)
    listed = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert listed == index
    assert [c["name"] for c in listed["cases"]] == ["case_000", "case_001"]
    assert {c["look"] for c in listed["cases"]} == {"dsa", "fluoro"}
    assert len({c["seed"] for c in listed["cases"]}) == 2
    for entry in listed["cases"]:
        assert (tmp_path / "ds" / entry["path"] / "run.dcm").is_file()
    again = generate_dataset(tmp_path / "ds2", cases=2, frames=3, seed=9, size=128)
    assert again["cases"] == index["cases"]
    assert not list((tmp_path / "ds").glob(".*"))  # no temporary folders left behind


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        generate_case(1, frames=0)
    with pytest.raises(ValueError):
        generate_case(1, size=100)
    with pytest.raises(ValueError):
        generate_case(1, look="cine")
