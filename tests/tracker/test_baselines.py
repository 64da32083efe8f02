"""Each classical baseline follows an easy target and loses confidence when it vanishes."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from annotations.boxes import Box
from tracker.baselines.filtered import (
    EKFNCCTracker,
    coordinated_turn,
    coordinated_turn_jacobian,
)
from tracker.baselines.ncc import NCCTracker, TemplateMatcher
from tracker.baselines.opencv import MILTracker
from tracker.base import AtWorkingScale
from tracker.builder import TRACKER_NAMES, build_tracker
from tracking_sequences import blob_sequence, center_errors, track

BASELINES = [name for name in TRACKER_NAMES if name != "siamese"]
NCC_FAMILY = [name for name in BASELINES if name.startswith("ncc")]

# Mean centre error (px) each must stay under on a slow, clean blob (a box left where it
# started would be 34 px off on average). MIL's boosting over coarse random Haar features
# wanders by a few pixels even here: over its seeds 1-12, means of 2.0-5.6 px and maxima up
# to 13.7 px; it still never loses the blob.
EASY_MEAN_ERROR = {"csrt": 2.0, "kcf": 2.0, "mil": 10.0, "ncc+particle": 1.0}
EASY_MAX_ERROR = {"mil": 16.0}


@pytest.fixture(scope="module")
def slow_blob():
    return blob_sequence(frames=40)


@pytest.mark.parametrize("name", BASELINES)
def test_each_baseline_follows_a_slow_blob(name, slow_blob):
    frames, truth = slow_blob
    boxes, confidences = track(build_tracker(name), frames, truth[0])
    errors = center_errors(boxes, truth[1:])
    assert len(boxes) == len(frames) - 1
    assert errors.mean() < EASY_MEAN_ERROR.get(name, 0.5), errors
    assert errors.max() < EASY_MAX_ERROR.get(name, 12.0)  # never (much) further than one box from the target
    assert all(0.0 <= c <= 1.0 for c in confidences)
    # Confidence is the template's match where the box is. MIL's offset of a few pixels varies
    # with its seed, but its confidence always falls as its box leaves the blob (correlation
    # with the error -0.82 to -0.99 over seeds 1-12).
    if name == "mil":
        assert np.corrcoef(errors, confidences)[0, 1] < -0.5
    else:
        assert np.mean(confidences) > 0.6
    # The box keeps the tip's size: trackers report where the tip is, not how big.
    assert all(abs(b.width - truth[0].width) < 1e-6 and abs(b.height - truth[0].height) < 1e-6 for b in boxes)


@pytest.mark.parametrize("name", [name for name in BASELINES if name != "mil"])
def test_confidence_drops_when_the_target_vanishes(name):
    frames, truth = blob_sequence(frames=40, vanish_from=25)
    boxes, confidences = track(build_tracker(name), frames, truth[0])
    confidences = np.asarray(confidences)
    visible = confidences[:23]  # updates 1..23 see the blob
    gone = np.mean(confidences[25:])  # updates 26.. see only noise
    assert gone < 0.5 * np.mean(visible), (np.mean(visible), gone)


def test_mil_confidence_is_high_on_the_blob_and_drops_when_it_vanishes():
    """MIL's box wanders by a few px with its seed (see EASY_MEAN_ERROR) and its confidence is
    the template's match where that box is, so it is judged on the visible frames where the box
    is on the blob. With three of the seeds 1-12 MIL stays 2.5-8 px off the whole time (the
    others: on-blob confidence 0.69-0.91, after the vanish 0.008-0.069); such a run says nothing
    about the confidence, so MIL gets up to five seeds to come onto the blob at least once."""
    frames, truth = blob_sequence(frames=40, vanish_from=25)
    for seed in range(1, 6):
        boxes, confidences = track(MILTracker(seed=seed), frames, truth[0])
        confidences = np.asarray(confidences)
        on_blob = center_errors(boxes[:23], truth[1:24]) < 2.5  # updates 1..23 see the blob
        if on_blob.any():
            break
    else:
        pytest.fail("MIL's box never came within 2.5 px of the blob with seeds 1-5")
    on_blob_confidence = np.mean(confidences[:23][on_blob])
    gone = np.mean(confidences[25:])  # updates 26.. see only noise
    assert on_blob_confidence > 0.5, on_blob_confidence
    assert gone < 0.3 * on_blob_confidence, (on_blob_confidence, gone)


def test_mil_repeats_whatever_ran_before_it(slow_blob):
    """OpenCV's MIL draws its Haar features with the C library's rand(), shared by the whole
    process: a run must not depend on what called rand() before it (an earlier MIL run,
    onnxruntime). The second run here follows the first and a hundred draws from rand()."""
    frames, truth = slow_blob
    first, _ = track(build_tracker("mil"), frames, truth[0])
    libc = ctypes.CDLL(None)
    for _ in range(100):
        libc.rand()
    second, _ = track(build_tracker("mil"), frames, truth[0])
    assert [box.as_list() for box in second] == [box.as_list() for box in first]
    other_seed, _ = track(MILTracker(seed=2), frames, truth[0])  # the seed is what decides
    assert [box.as_list() for box in other_seed] != [box.as_list() for box in first]


def test_ncc_peak_is_refined_below_a_pixel(slow_blob):
    frames, truth = slow_blob
    boxes, _ = track(NCCTracker(), frames, truth[0])
    # An integer-only peak would be off by ~0.4 px on average for these fractional steps.
    assert center_errors(boxes, truth[1:]).mean() < 0.2


def test_ncc_follows_a_fast_heartbeat_loop():
    """Tips move ~9 px per frame with the heartbeat: the search window must cover that."""
    frames, truth = blob_sequence(frames=8, size=200, start=(30.0, 30.0), step=(17.0, 11.0))  # 20 px per frame
    boxes, _ = track(NCCTracker(), frames, truth[0])
    assert center_errors(boxes, truth[1:]).max() < 1.0


def test_template_match_score_map_agrees_with_the_peak(slow_blob):
    frames, truth = slow_blob
    matcher = TemplateMatcher(frames[0], truth[0])
    match = matcher.match(frames[5], truth[4].center, radius=16)
    assert match.center == pytest.approx(truth[5].center, abs=0.3)
    # The bilinear lookup at the refined peak is about the peak score, and far off it is low.
    assert float(match.score_at(*match.center)) == pytest.approx(match.score, abs=0.05)
    assert float(match.score_at(match.center[0] + 10, match.center[1])) < 0.5
    assert float(match.score_at(-500.0, -500.0)) == -1.0  # outside the window


@pytest.mark.parametrize("omega", [0.0, 1e-6, 0.3, -0.5])
def test_ekf_jacobian_matches_finite_differences(omega):
    state = np.array([100.0, 80.0, 6.0, -3.0, omega])
    jacobian = coordinated_turn_jacobian(state)
    step = 1e-6
    numeric = np.column_stack([
        (coordinated_turn(state + step * unit) - coordinated_turn(state - step * unit)) / (2 * step)
        for unit in np.eye(5)
    ])
    assert jacobian == pytest.approx(numeric, abs=1e-4)


def test_ekf_moves_along_an_arc_not_a_line():
    """The EKF's motion model is nonlinear: a turning state curves, unlike constant velocity."""
    state = np.array([0.0, 0.0, 10.0, 0.0, 0.5])
    moved = coordinated_turn(state)
    assert moved[1] > 1.0  # turned towards +y
    assert np.hypot(moved[2], moved[3]) == pytest.approx(10.0)  # speed kept, heading rotated
    tracker = EKFNCCTracker()
    frames, truth = blob_sequence(frames=3)
    tracker.init(frames[0], truth[0])
    tracker._filter.x = state.copy()
    tracker._predict()
    assert tracker._filter.x[:2] == pytest.approx(moved[:2])


def test_trackers_accept_a_box_at_the_image_border():
    frames, _ = blob_sequence(frames=5, start=(3.0, 3.0), step=(1.0, 1.0))
    for name in BASELINES:
        tracker = build_tracker(name)
        tracker.init(frames[0], Box.from_center(3.0, 3.0, 12.0))
        box, confidence = tracker.update(frames[1])
        assert 0.0 <= confidence <= 1.0
        assert box.center_distance(Box.from_center(4.0, 4.0, 12.0)) < 6.0, name


def test_ncc_follows_a_synthetic_xray_tip():
    synthetic = pytest.importorskip("annotations.synthetic")
    # an easy, slow tip: under 3 px a frame, always seen (a calm run at 30 fps, plainly exposed)
    case = synthetic.generate_case(6, frames=12, size=256, families={
        "target": "wire_tip", "motion": "calm", "frame_rate": "30", "pan": "none", "look": "fluoro", "contrast": "none",
        "dose": "high", "lag": "none", "compression": "none", "window": "matched"})
    assert np.hypot(*np.diff(case.tip_points, axis=0).T).max() < 3.0 and all(case.visible)
    boxes, confidences = track(NCCTracker(), case.frames, case.boxes[0])
    errors = center_errors(boxes, case.boxes[1:])
    assert np.median(errors) < 2.5, errors
    assert min(confidences) > 0.3


def test_unknown_tracker_name_is_bad_input():
    from annotations.errors import BadInputError

    with pytest.raises(BadInputError, match="unknown tracker"):
        build_tracker("nope")


def test_a_baseline_sees_a_1024_px_run_at_the_working_scale_and_answers_in_its_pixels():
    # 40 px a frame at 1024 px is 20 px at 512: beyond NCC's 32 px search radius natively, within it shrunk
    frames, truth = blob_sequence(frames=10, size=1024, start=(200.0, 500.0), step=(40.0, 0.0))
    built = build_tracker("ncc")
    assert isinstance(built, AtWorkingScale) and built.model_version == "ncc"
    shrunk = center_errors(track(built, frames, truth[0])[0], truth[1:])
    assert built.scale == 2.0 and shrunk.max() < 3.0
    native = center_errors(track(NCCTracker(), frames, truth[0])[0], truth[1:])
    assert native.max() > 20.0
    small, small_truth = blob_sequence(frames=5)
    track(built, small, small_truth[0])
    assert built.scale == 1.0  # 128 px: as it is


def test_the_particle_filter_repeats_its_track_whatever_numpys_global_state():
    """filterpy's resampling draws from numpy's global state; the tracker seeds it for the call
    and restores it, so the same seed and frames give the same track (the bench's rows repeat)
    and the caller's random state is untouched."""
    frames, truth = blob_sequence(frames=40, vanish_from=25)  # the vanish makes it resample
    runs = []
    for global_seed in (1, 2):
        np.random.seed(global_seed)
        before = np.random.get_state()[1].copy()
        tracker = build_tracker("ncc+particle")
        boxes, _ = track(tracker, frames, truth[0])
        assert np.array_equal(np.random.get_state()[1], before)
        again, _ = track(tracker, frames, truth[0])  # a second init of the same tracker, too
        runs += [boxes, again]
    centres = [[b.center for b in boxes] for boxes in runs]
    assert all(c == centres[0] for c in centres[1:])
