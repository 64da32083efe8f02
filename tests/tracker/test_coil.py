"""The walk along the guidewire's coil: on drawn frames where the answer is known, and on a
generated run where the network alone loses the tip to the coil's other end."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from annotations.synthetic import generate_case
from tracker.coil import CoilImage, CoilWalkPolicy, distal_end, follow, measure, other_end, proximal_end
from benchmarks.evaluate import track_case
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.runtime import SearchPolicy, SiameseTracker

POLICY = CoilWalkPolicy()
TIP = np.array([150.0, 200.0])
COIL_END = np.array([210.0, 170.0])  # 67 px from the tip
SHAFT_END = np.array([400.0, 60.0])


def _frame(beyond_darkness: float = 0.0, seed: int = 0, coil_darkness: float = 60.0,
           beyond_share: float = 1.5) -> np.ndarray:
    """A noisy grey background; a dark 2 px coil from TIP to COIL_END (``coil_darkness``; 0:
    hidden), a faint 1 px shaft on to SHAFT_END, and optionally a ridge of ``beyond_darkness``
    continuing past the tip for ``beyond_share`` of the coil's length."""
    image = np.full((320, 480), 140.0, np.float32)
    lines = np.zeros_like(image)
    def draw(a, b, width, darkness):
        layer = np.zeros_like(image)
        cv2.line(layer, tuple(int(v) for v in a), tuple(int(v) for v in b), 1.0, width, cv2.LINE_AA)
        np.maximum(lines, layer * darkness, out=lines)
    if coil_darkness:
        draw(TIP, COIL_END, 2, coil_darkness)
    draw(COIL_END, SHAFT_END, 1, 20.0)
    if beyond_darkness:
        draw(TIP, TIP + (TIP - COIL_END) * beyond_share, 2, beyond_darkness)
    image -= cv2.GaussianBlur(lines, (0, 0), 0.8)
    image += np.random.default_rng(seed).normal(0.0, 4.0, image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


def _unit(vector) -> np.ndarray:
    vector = np.asarray(vector, float)
    return vector / np.linalg.norm(vector)


def test_measure_finds_the_coil_direction_and_length_at_the_tip():
    coil = measure(CoilImage(_frame()), tuple(TIP), POLICY)
    assert coil.usable
    assert float(np.dot(coil.direction, _unit(COIL_END - TIP))) > 0.95
    assert abs(coil.length_px - np.linalg.norm(COIL_END - TIP)) < 10.0


@pytest.mark.parametrize("share", [1.0, 0.5], ids=["from-the-proximal-end", "from-mid-coil"])
def test_a_point_on_the_coil_walks_to_the_tip(share):
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    start = TIP + share * (COIL_END - TIP)
    end = distal_end(CoilImage(frame), tuple(start), coil, POLICY)
    assert end is not None and np.linalg.norm(np.asarray(end) - TIP) < 4.0


def test_the_tip_itself_and_a_point_off_the_wire_stay_where_they_are():
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    assert distal_end(CoilImage(frame), tuple(TIP), coil, POLICY) is None
    assert distal_end(CoilImage(frame), (100.0, 80.0), coil, POLICY) is None


def test_a_fainter_ridge_beyond_the_tip_is_not_walked():
    frame = _frame(beyond_darkness=25.0)
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    assert coil.usable
    assert distal_end(CoilImage(frame), tuple(TIP), coil, POLICY) is None


def test_a_ridge_beyond_the_tip_as_dark_as_the_coil_turns_the_walk_off():
    coil = measure(CoilImage(_frame(beyond_darkness=60.0)), tuple(TIP), POLICY)
    assert not coil.usable


def test_the_direction_follows_a_turning_coil_and_holds_where_the_ridge_is_faint():
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    turned = replace(coil, direction=(0.0, -1.0))  # about 60 degrees off the coil
    followed = follow(CoilImage(frame), tuple(TIP), turned, POLICY)
    assert float(np.dot(followed.direction, _unit(COIL_END - TIP))) > 0.95
    blank = np.full_like(frame, 140)
    assert follow(CoilImage(blank), tuple(TIP), coil, POLICY) == coil


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
@pytest.mark.parametrize("seed, network", [(9737, "one"), (9715, "previous")])
def test_the_walk_keeps_a_run_the_network_alone_loses_to_the_coils_other_end(seed, network, one_network,
                                                                             previous_network):
    # held out from training (9700-9747 chose the training seeds). With a position held still,
    # one network (conftest) fails 30 % of 9737 without the walk and 1 % with it; the network
    # shipped before the average (conftest) 93 % of 9715 without it (52 frames on the coil's other
    # end) and none with it. The shipped average keeps 9715 without the walk
    case = generate_case(seed, frames=90)
    visible = [i for i, seen in enumerate(case.visible) if seen]
    weights = one_network if network == "one" else previous_network

    def track(policy):
        tracker = SiameseTracker(weights, num_threads=1, policy=policy)
        tracker.init(case.frames[visible[0]], case.boxes[visible[0]])
        errors, on_coil_end = [], 0
        for index in range(visible[0] + 1, len(case.frames)):
            box, _ = tracker.update(case.frames[index])
            if case.visible[index]:
                errors.append(box.center_distance(case.boxes[index]))
                on_coil_end += np.hypot(*(np.asarray(box.center) - case.coil_ends[index])) < 8
        return np.asarray(errors), on_coil_end, tracker

    # a lost position held still, and a reach that grows by 15 px a lost frame: with the
    # position carried along by its surroundings (the default) this run is kept without the walk
    held = dict(context_size=None, jump_growth_px=15.0)
    plain_errors, plain_on_coil_end, _ = track(SearchPolicy(coil_walk=None, **held))
    errors, on_coil_end, tracker = track(SearchPolicy(**held))
    assert (plain_errors > 5).mean() > 0.2 and plain_on_coil_end >= 10
    assert (errors > 5).mean() < 0.1 and on_coil_end < plain_on_coil_end / 2
    assert tracker.coil.usable and tracker.coil_moves >= 1


@pytest.mark.parametrize("around", [(150.0, 200.0), (2.0, 3.0), (477.0, 160.0), (-30.0, 400.0)],
                         ids=["inside", "corner", "right-edge", "off-frame"])
def test_a_window_around_the_peak_measures_what_the_whole_frame_does(around):
    frame = _frame()
    rng = np.random.default_rng(1)
    whole = CoilImage(frame)
    for spread in (20.0, 300.0):  # inside the first window, then far beyond it
        points = (np.asarray(around) + rng.uniform(-spread, spread, (400, 2))).astype(np.float32)
        windowed = CoilImage(frame, around=around)
        # equal up to the blur's rounding, which depends on the array's width (OpenCV's SIMD tails)
        np.testing.assert_allclose(windowed.ridge(points[0], [[1.0, 0.0], [0.0, 1.0]]),
                                   whole.ridge(points[0], [[1.0, 0.0], [0.0, 1.0]]), atol=1e-3)
        np.testing.assert_allclose(windowed._sample(points), whole._sample(points), atol=1e-3)


def test_the_proximal_end_is_walked_from_the_tip():
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    end = proximal_end(CoilImage(frame), tuple(TIP), coil, POLICY)
    assert end is not None and np.linalg.norm(np.asarray(end) - COIL_END) < 6.0
    assert proximal_end(CoilImage(np.full_like(frame, 140)), tuple(TIP), coil, POLICY) is None


def test_the_other_end_of_a_coil_found_at_its_proximal_end_is_its_tip():
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    held = tuple(TIP + np.array([3.0, -2.0]))  # where a hidden tip was held
    end = other_end(CoilImage(frame), tuple(COIL_END), held, coil, POLICY)
    assert end is not None and np.linalg.norm(np.asarray(end) - TIP) < 6.0


def test_the_tip_is_not_moved_to_the_proximal_end_even_when_held_there():
    """The two ends are told apart by what lies straight beyond them: the shaft beyond the
    proximal end, nothing beyond the tip."""
    frame = _frame()
    coil = measure(CoilImage(frame), tuple(TIP), POLICY)
    assert other_end(CoilImage(frame), tuple(TIP), tuple(COIL_END), coil, POLICY) is None
    near = tuple(COIL_END + 0.3 * (TIP - COIL_END))  # held less than half a coil away
    assert other_end(CoilImage(frame), tuple(COIL_END), near, coil, POLICY) is None


def _band_frame(darkness: float, seed: int = 0) -> np.ndarray:
    """The coil hidden and a ridge of ``darkness`` (the coil's is 60) running on from the tip,
    as far as the coil is long: a contrast-filled vessel, or the catheter, lying over the tip."""
    return _frame(beyond_darkness=darkness, seed=seed, coil_darkness=0.0, beyond_share=1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_ridge_fainter_than_three_quarters_of_the_coil_does_not_take_the_tip_away(seed):
    """From the tip, a band two thirds as dark as the coil runs the coil's length: the lengths add
    up as they do from the coil's proximal end, and at a share of 0.6 the walk took the track off
    the tip along it. A band as dark as the coil is still walked."""
    coil = measure(CoilImage(_frame(seed=seed)), tuple(TIP), POLICY)
    faint = _band_frame(40.0, seed)
    assert distal_end(CoilImage(faint), tuple(TIP), coil, replace(POLICY, path_share=0.6)) is not None
    assert distal_end(CoilImage(faint), tuple(TIP), coil, POLICY) is None
    end = distal_end(CoilImage(_band_frame(60.0, seed)), tuple(TIP), coil, POLICY)
    assert end is not None and np.linalg.norm(np.asarray(end) - (2 * TIP - COIL_END)) < 6.0


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_a_tip_lying_on_the_catheter_is_not_walked_off_along_it():
    """70775 (fresh at stop 22, the worst of 70000-70999): from frame 3 the tip lies on the guiding
    catheter, a dark band wider than the coil. At a share of 0.6 the walk followed the band 57 px
    from the right track and the run never came back (87 of 89 frames failed); at 0.75 the band
    is not taken for the coil."""
    case = generate_case(70775, frames=90)

    def failed(policy: SearchPolicy) -> tuple[int, SiameseTracker]:
        tracker = SiameseTracker(num_threads=1, policy=policy)
        return int((np.asarray(track_case(tracker, case)["error"]) > 5).sum()), tracker

    before, walked = failed(SearchPolicy(coil_walk=replace(POLICY, path_share=0.6)))
    after, _ = failed(SearchPolicy())
    assert walked.coil is not None and walked.coil.usable and walked.coil_moves >= 1
    assert before > 40 and after <= 3
