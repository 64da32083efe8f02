"""Synthetic coronary runs: determinism, families, geometry of the truth, motion, visibility, and
the files on disk (DICOM read back with pydicom and tiptrack's reader, LabelMe files with
labelme's own reader)."""

from __future__ import annotations

import json

import numpy as np
import pydicom
import pytest
from labelme._label_file import LabelFile

from annotations.boxes import Box
from annotations.labelme_io import read_annotator_folder
from annotations.sequence import open_sequence
from annotations.synthetic import generate_case, generate_dataset, simulate_annotators, write_case
from annotations.synthetic.devices import TO_CORNERS, Guidewire, draw_wire, resample
from annotations.synthetic.families import FAMILIES, draw_families, excluding, parse_family_choice
from annotations.synthetic.scene import FRAME_TIMES_MS, build_scene
from annotations.synthetic.targets import TARGETS

# What a clean look means in the tests that check the drawing itself: no noise model or display
# mapping hides a target there.
CLEAR = {"look": "fluoro", "contrast": "none", "detector": "8bit", "window": "matched", "tone": "log",
         "dose": "high", "lag": "none", "compression": "none"}


@pytest.fixture(scope="module")
def small_case():
    return generate_case(11, frames=12, size=256)


@pytest.fixture(scope="module")
def written_case(tmp_path_factory):
    # Stored as a 12-bit MONOCHROME1 detector would store it: the reader must give the frames back.
    case = generate_case(5, frames=40, size=256, look="fluoro",
                         families={"detector": "12bit", "polarity": "monochrome1", "compression": "none"})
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
    assert case.look in ("dsa", "fluoro") and case.look == case.families["look"]
    assert set(case.families) == set(FAMILIES)
    assert case.frame_time_ms == FRAME_TIMES_MS[case.families["frame_rate"]]
    # 0.25-0.35 mm at 512 px, so twice that at 256 px.
    assert 0.5 <= case.pixel_spacing_mm <= 0.7
    for key in ("PatientName", "PatientID", "PatientBirthDate", "InstitutionName", "ReferringPhysicianName",
                "PerformingPhysicianName", "OperatorsName", "AccessionNumber", "StudyID"):
        assert len(case.patient[key]) >= 5
    assert float(case.frames.std()) > 5  # not blank


@pytest.mark.parametrize("target", TARGETS)
def test_boxes_inside_image_sized_like_readers_draw_them_and_around_the_target(target):
    case = generate_case(1, frames=15, size=512, families={"target": target})
    assert case.target == target and case.families["target"] == target
    for box, point in zip(case.boxes, case.tip_points):
        assert box.is_inside(512, 512)
        assert 9.0 <= box.width <= 15.0 and 9.0 <= box.height <= 15.0
        if not (box.width / 2 < point[0] < 512 - box.width / 2 and box.height / 2 < point[1] < 512 - box.height / 2):
            continue  # the box stays in the image when the target leaves it
        assert box.x1 <= point[0] <= box.x2 and box.y1 <= point[1] <= box.y2
        if target in ("balloon_marker", "stent_marker", "microcatheter_tip"):
            assert np.allclose(box.center, point, atol=1e-3)  # a marker band is boxed on its centre


def _darker_than_around(image: np.ndarray, point, margin: float = 3.0) -> bool:
    """The darkest pixel on ``point`` is darker than the median of the 21 px square around it."""
    cx, cy = (int(v) for v in point)
    inner = image[max(cy - 1, 0):cy + 2, max(cx - 1, 0):cx + 2].min()
    ring = np.median(image[max(cy - 10, 0):cy + 11, max(cx - 10, 0):cx + 11])
    return inner < ring - margin


@pytest.mark.parametrize("target", TARGETS)
def test_each_target_is_drawn_dense_where_the_truth_says(target):
    """In visible frames, whatever the other families drew, the target is dark against its surround."""
    darker = []
    for seed in range(6):
        case = generate_case(seed, frames=16, size=256, families={"target": target})
        darker += [_darker_than_around(image.astype(float), point)
                   for image, point, seen in zip(case.frames, case.tip_points, case.visible) if seen]
    assert len(darker) >= 20 and np.mean(darker) > 0.85, (len(darker), np.mean(darker))


@pytest.mark.parametrize("target", TARGETS)
def test_look_alikes_are_recorded_where_something_dense_is_drawn(target):
    """The look-alikes the sampler centres negative crops on: one column per named kind, and dark
    in the frame where they lie in the field (a clean look, busy clutter)."""
    case = generate_case(2, frames=8, size=256, families={**CLEAR, "target": target, "clutter": "busy"})
    kinds = case.look_alike_kinds
    assert case.look_alikes.shape == (8, len(kinds), 2) and len(kinds) >= 1
    assert np.array_equal(case.distractors, case.look_alikes[:, 0])
    assert {"sternal_wire", "electrode", "clip", "pacing_lead_tip", "second_wire_tip"} & set(kinds)
    device = {"wire_tip": {"catheter_end", "coil_end"}, "catheter_end": {"wire_tip", "coil_end", "catheter_bend"},
              "balloon_marker": {"proximal_marker", "coil_end", "wire_tip"},
              "stent_marker": {"proximal_marker", "coil_end", "wire_tip"},
              "microcatheter_tip": {"wire_tip", "coil_end"}}[target]
    assert set(kinds) & device
    darker, inside = [], 0
    for frame in range(8):
        for kind, (x, y) in zip(kinds, case.look_alikes[frame]):
            if kind == "catheter_bend" or not (12 <= x < 244 and 12 <= y < 244):
                continue
            inside += 1
            darker.append(_darker_than_around(case.frames[frame].astype(float), (x, y), margin=2.0))
    assert inside >= 8 and np.mean(darker) > 0.7, (inside, np.mean(darker))


def test_a_balloon_has_two_markers_on_the_wire_and_the_wire_goes_on_beyond():
    scene = build_scene(4, 12, 512, families={"target": "balloon_marker"})
    rider, wire = scene.rider, scene.wire
    spacing_mm = rider.spacing * scene.pixel_spacing_mm
    assert 5.0 <= spacing_mm <= 30.0 and rider.markers == 2
    for frame in range(12):
        inserted = float(scene.schedule.lengths[frame])
        # the coil lies wholly beyond the distal marker
        assert inserted - wire.tip_segment > float(rider.distal[frame])
        assert rider.proximal(frame) >= wire.entry


def test_tip_motion_is_that_of_a_coronary_run():
    """At 15 fps the target moves about 9 px a frame on average, up to about 25 px (512 px), whatever
    the target; at 30 fps half as far."""
    steps, runs = [], []
    for seed in range(12):
        trajectory = build_scene(seed, 90, 512, families={"frame_rate": "15"}).target_trajectory()
        step = np.hypot(*np.diff(trajectory, axis=0).T)
        steps.append(step)
        runs.append(step.mean())
    every = np.concatenate(steps)
    assert 7.0 <= every.mean() <= 11.0 and 18.0 <= np.percentile(every, 99) <= 32.0 and every.max() <= 50.0
    assert min(runs) >= 2.0
    for target in TARGETS:
        mean = np.mean([np.hypot(*np.diff(build_scene(seed, 60, 512, families={"target": target, "frame_rate": "15"})
                                           .target_trajectory(), axis=0).T).mean() for seed in range(4)])
        assert 5.0 <= mean <= 13.0, (target, mean)
    fast = np.concatenate([np.hypot(*np.diff(build_scene(seed, 90, 512, families={"frame_rate": "30"})
                                             .target_trajectory(), axis=0).T) for seed in range(12)])
    assert 0.4 <= fast.mean() / every.mean() <= 0.62


def test_the_motion_family_orders_the_amplitude():
    means = {}
    for strength in FAMILIES["motion"].values:
        means[strength] = np.mean([np.hypot(*np.diff(build_scene(seed, 60, 512, families={
            "motion": strength, "frame_rate": "15"}).target_trajectory(), axis=0).T).mean() for seed in range(6)])
    assert means["calm"] < means["typical"] < means["strong"]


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


def _centroid(layer: np.ndarray) -> np.ndarray:
    """The intensity centroid in pixel-corner coordinates: pixel (i, j) spans [i, i + 1) x [j, j + 1)."""
    rows, cols = np.indices(layer.shape)
    weight = layer.astype(np.float64)
    return np.array([((cols + 0.5) * weight).sum(), ((rows + 0.5) * weight).sum()]) / weight.sum()


@pytest.mark.parametrize("start, end", [((20.0, 50.3), (100.0, 50.3)), ((40.7, 10.0), (40.7, 90.0)),
                                        ((20.2, 20.0), (90.2, 90.0))])
def test_a_label_made_from_a_drawn_point_lies_on_it_in_corner_coordinates(start, end):
    """The labels, boxes and crops count pixel i as [i, i + 1); cv2 draws point p on pixel index p.
    A wire drawn through points must be centred on those points plus TO_CORNERS: the generator's labels
    before 2026-12-21 lay half a pixel up and left of the drawn tip."""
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
    """``tip_cover`` is the density over the target as a share of its own: the thresholds that hide
    it (a vessel at least as dense, another device or clutter 1.2 times) bound it where the target
    is seen, and a target hidden by dense contrast lies under a dense band."""
    covered_and_seen = 0
    for seed in range(6):
        case = generate_case(seed, frames=20, size=256, families={"contrast": "dense"})
        assert case.tip_cover.shape == (20,) and (case.tip_cover >= 0).all()
        for seen, reason, cover in zip(case.visible, case.hidden_reasons, case.tip_cover):
            if seen:
                assert cover <= 1.2 + 1e-6
                covered_and_seen += cover >= 0.5
            elif reason == "dense_contrast":
                assert cover > 0.6
            elif reason in ("behind_device", "behind_clutter"):
                assert cover > 1.2
            elif reason == "outside_field":
                assert cover == 0.0
    assert covered_and_seen > 0  # visible targets under a band exist: what training may draw more of


def test_a_target_out_of_the_field_is_never_visible():
    """Wherever the target lies outside the image or the image-intensifier circle (the table pans
    it out of view), it is not visible, and says so."""
    checked = 0
    for seed in range(10):
        families = {"field": "circle", "pan": "pan", "frame_rate": "7.5"}
        scene_case = generate_case(seed, frames=40, size=128, families=families)
        scene = build_scene(seed, 40, 128, families=families)
        mask = scene.field_of_view.mask
        for point, seen, reason in zip(scene_case.tip_points - TO_CORNERS, scene_case.visible, scene_case.hidden_reasons):
            x, y = (int(np.floor(v)) for v in point)
            outside = not (0 <= x < 128 and 0 <= y < 128) or mask[y, x] < 0.5
            if outside:
                checked += 1
                assert not seen and reason == "outside_field"
    assert checked >= 3


def test_families_are_drawn_each_from_its_own_stream():
    drawn = [draw_families(seed) for seed in range(400)]
    for name, family in FAMILIES.items():
        counts = {value: sum(d[name] == value for d in drawn) for value in family.values}
        assert set(counts) == set(family.values)
        for value, share in zip(family.values, family.shares):
            assert abs(counts[value] / 400 - share) < 0.08, (name, value, counts)
    # Pinning or excluding one family leaves every other family's draw as it was.
    for seed in range(50):
        free = draw_families(seed)
        pinned = draw_families(seed, {"target": "stent_marker"})
        without = draw_families(seed, {"target": excluding("wire_tip", "catheter_end")})
        assert pinned["target"] == "stent_marker" and without["target"] not in ("wire_tip", "catheter_end")
        for name in FAMILIES:
            if name != "target":
                assert free[name] == pinned[name] == without[name]


def test_families_are_pinned_restricted_or_excluded_and_a_typo_is_an_error():
    assert generate_case(3, frames=2, size=64, families={"target": "balloon_marker"}).target == "balloon_marker"
    restricted = {generate_case(seed, frames=1, size=64, families={"frame_rate": ("7.5", "30")}).families["frame_rate"]
                  for seed in range(8)}
    assert restricted == {"7.5", "30"}
    assert parse_family_choice("target=balloon_marker") == ("target", "balloon_marker")
    assert parse_family_choice("frame_rate=7.5,30") == ("frame_rate", ("7.5", "30"))
    assert parse_family_choice("target!=wire_tip") == ("target", excluding("wire_tip"))
    for bad in ({"targets": "wire_tip"}, {"target": "guidewire"}, {"target": excluding(*TARGETS)}):
        with pytest.raises(ValueError):
            generate_case(1, frames=1, size=64, families=bad)
    with pytest.raises(ValueError):
        generate_case(1, frames=1, size=64, look="dsa", families={"look": "fluoro"})
    for text in ("target", "target=", "=wire_tip", "target=coil"):
        with pytest.raises(ValueError):
            parse_family_choice(text)


def test_same_seed_and_families_same_case_and_a_pinned_target_keeps_the_rest_of_the_run():
    first = generate_case(6, frames=3, size=128, families={"target": "microcatheter_tip"})
    again = generate_case(6, frames=3, size=128, families={"target": "microcatheter_tip"})
    assert np.array_equal(first.frames, again.frames) and first.boxes == again.boxes
    assert np.array_equal(first.look_alikes, again.look_alikes) and first.families == again.families
    other = generate_case(6, frames=3, size=128, families={"target": "catheter_end"})
    assert other.patient == first.patient and other.pixel_spacing_mm == first.pixel_spacing_mm
    assert {k: v for k, v in other.families.items() if k != "target"} == \
        {k: v for k, v in first.families.items() if k != "target"}
    assert not np.array_equal(other.tip_points, first.tip_points)


def test_the_display_families_change_what_a_reader_sees():
    """A wide VOI window leaves the content few grey levels; a narrow one clips; the recorded frame
    rate is the one drawn or given."""
    levels = {}
    for window in ("matched", "narrow", "wide"):
        case = generate_case(8, frames=2, size=128, families={**CLEAR, "look": "fluoro", "field": "open",
                                                             "detector": "16bit", "window": window})
        inside = case.frames[0][8:-8, 8:-8]
        levels[window] = (len(np.unique(inside)), float(np.mean((inside == 0) | (inside == 255))))
    assert levels["wide"][0] < levels["matched"][0]
    assert levels["narrow"][1] > levels["matched"][1]
    jpeg = generate_case(8, frames=2, size=128, families={"compression": "jpeg"})
    assert 50 <= jpeg.stored.jpeg_quality <= 95 and jpeg.stored.bits == 8
    assert generate_case(8, frames=2, size=128, frame_time_ms=40.0).families["frame_rate"] == "25"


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
    assert ds.Modality == "XA" and int(ds.NumberOfFrames) == 40 and ds.PhotometricInterpretation == "MONOCHROME1"
    assert int(ds.BitsStored) == 12 and int(ds.BitsAllocated) == 16 and ds.VOILUTFunction == "LINEAR_EXACT"
    assert np.array_equal(ds.pixel_array, case.stored.pixels)
    # Dense is dark on the stored values' reverse: the file stores MONOCHROME1 as a detector would.
    assert float(np.corrcoef(ds.pixel_array[0].ravel(), case.frames[0].ravel())[0, 1]) < -0.9
    corrected = float(ds.ImagerPixelSpacing[0]) / float(ds.EstimatedRadiographicMagnificationFactor)
    assert corrected == pytest.approx(case.pixel_spacing_mm, rel=1e-4)
    assert float(ds.FrameTime) == pytest.approx(case.frame_time_ms)
    assert str(ds.PatientName) == case.patient["PatientName"] and ds.PatientID == case.patient["PatientID"]
    assert ds.InstitutionName == case.patient["InstitutionName"]
    assert ds.StudyDate == case.patient["StudyDate"]
    again = write_case(case, out.parent / "again")
    assert pydicom.dcmread(again / "run.dcm").SOPInstanceUID == ds.SOPInstanceUID  # seeded UIDs


def test_sequence_loader_reads_the_calibration(written_case):
    case, out = written_case
    with open_sequence(out / "run.dcm") as sequence:
        assert len(sequence) == 40 and sequence.modality == "XA"
        assert sequence.pixel_spacing_mm == pytest.approx(case.pixel_spacing_mm, rel=1e-4)
        assert "EstimatedRadiographicMagnificationFactor" in sequence.spacing_source
        # The reader's VOI window and MONOCHROME1 inversion give the case's frames back, bit for bit.
        assert all(np.array_equal(sequence.frame(frame), case.frames[frame]) for frame in range(40))


def test_labelme_files_load_with_labelme_and_match_the_recorded_events(written_case):
    case, out = written_case
    truth = json.loads((out / "ground_truth.json").read_text())
    assert truth["boxes"] == [box.as_list(3) for box in case.boxes]
    assert truth["visible"] == case.visible and truth["look"] == "fluoro"
    assert truth["families"] == case.families and truth["target"] == case.target
    assert truth["look_alike_kinds"] == list(case.look_alike_kinds)
    assert np.allclose(truth["look_alikes"], case.look_alikes, atol=0.01)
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
            elif not event and case.visible[frame]:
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


def test_dataset_has_both_looks_every_target_distinct_seeds_and_an_index(tmp_path):
    index = generate_dataset(tmp_path / "ds", cases=5, frames=2, seed=9, size=64)
    listed = json.loads((tmp_path / "ds" / "dataset.json").read_text())
    assert listed == index
    assert [c["name"] for c in listed["cases"]] == [f"case_{i:03d}" for i in range(5)]
    assert {c["look"] for c in listed["cases"]} == {"dsa", "fluoro"}
    assert [c["target"] for c in listed["cases"]] == list(TARGETS)  # small datasets still show every target
    assert len({c["seed"] for c in listed["cases"]}) == 5
    for entry in listed["cases"]:
        assert (tmp_path / "ds" / entry["path"] / "run.dcm").is_file()
        truth = json.loads((tmp_path / "ds" / entry["path"] / "ground_truth.json").read_text())
        assert entry["families"] == truth["families"] and set(truth["families"]) == set(FAMILIES)
    again = generate_dataset(tmp_path / "ds2", cases=5, frames=2, seed=9, size=64)
    assert again["cases"] == index["cases"]
    assert not list((tmp_path / "ds").glob(".*"))  # no temporary folders left behind
    held_out = generate_dataset(tmp_path / "ds3", cases=3, frames=2, seed=9, size=64,
                                families={"target": excluding("wire_tip"), "contrast": "dense"})
    assert held_out["families"] == {"target": "!=wire_tip", "contrast": "dense"}
    assert all(c["target"] != "wire_tip" and c["families"]["contrast"] == "dense" for c in held_out["cases"])
    with pytest.raises(ValueError):
        generate_dataset(tmp_path / "ds4", cases=1, frames=2, seed=9, size=64, cycle=("colour",))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError):
        generate_case(1, frames=0)
    with pytest.raises(ValueError):
        generate_case(1, size=100)
    with pytest.raises(ValueError):
        generate_case(1, look="cine")
