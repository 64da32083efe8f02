"""Known distractors: followed on drawn frames where the answer is known, and on generated runs
where the network alone loses the tip to the catheter's tip, or where a look-alike lies on
the tip's own path."""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import cv2
import numpy as np
import pytest

from annotations.synthetic import generate_case
from tracker.distractors import DistractorPolicy, Distractors
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.runtime import SearchPolicy, SiameseTracker

POLICY = DistractorPolicy()
END = np.array([200.0, 150.0])  # where the drawn catheter ends
STEP = np.array([6.0, -4.0])  # px the heart moves everything per frame
FAR = (390.0, 310.0)  # a tip far from the look-alike


def _scene() -> np.ndarray:
    """Smooth grey texture with a 5 px dark tube ending at END."""
    rng = np.random.default_rng(3)
    image = cv2.GaussianBlur(rng.normal(140.0, 30.0, (320, 400)).astype(np.float32), (0, 0), 4.0)
    cv2.line(image, (60, 290), tuple(int(v) for v in END), 60.0, 5, cv2.LINE_AA)
    return image


def _frame(shift, seed: int) -> np.ndarray:
    moved = cv2.warpAffine(_scene(), np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (400, 320),
                           borderMode=cv2.BORDER_REFLECT)
    moved += np.random.default_rng(seed).normal(0.0, 3.0, moved.shape)
    return np.clip(moved, 0, 255).astype(np.uint8)


def _noise(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (320, 400), dtype=np.uint8)


def test_a_look_alike_is_followed_as_everything_moves():
    followed = Distractors(_frame((0, 0), 0), [tuple(END)], POLICY)
    for k in range(1, 9):
        followed.carry(_frame(k * STEP, k), FAR)
        assert len(followed) == 1
        assert np.linalg.norm(np.asarray(followed.centers[0]) - (END + k * STEP)) < 1.0


def test_a_weak_match_holds_the_position_and_too_many_forget_the_look_alike():
    followed = Distractors(_frame((0, 0), 0), [tuple(END)], POLICY)
    followed.carry(_noise(1), FAR)  # an injection's frame: nothing matches
    assert followed.centers == [tuple(END)]
    followed.carry(_frame(STEP, 2), FAR)  # the patch of the last good frame finds it again
    assert np.linalg.norm(np.asarray(followed.centers[0]) - (END + STEP)) < 1.0
    for seed in range(POLICY.max_misses - 1):
        followed.carry(_noise(10 + seed), FAR)
        assert len(followed) == 1
    followed.carry(_noise(99), FAR)
    assert len(followed) == 0


def test_the_patch_of_init_follows_the_look_alike_through_the_run():
    followed = Distractors(_frame((0, 0), 0), [tuple(END)], POLICY)
    taken_at_init = followed.patches[0].copy()
    for k in range(1, 4):
        followed.carry(_frame(k * STEP, k), FAR)
        assert np.linalg.norm(np.asarray(followed.centers[0]) - (END + k * STEP)) < 1.0
        assert np.array_equal(followed.patches[0], taken_at_init)


def test_a_patch_taken_again_is_taken_only_while_it_does_not_hold_the_tip():
    # a patch taken where it holds the tip would slide onto the tip, and the mask would then hide it
    followed = Distractors(_frame((0, 0), 0), [tuple(END)], replace(POLICY, retake_patch=True))
    taken_at_init = followed.patches[0].copy()
    beside = tuple(END + STEP + (12.0, 0.0))  # the tip, within min_separation_px of the look-alike
    followed.carry(_frame(STEP, 1), beside)
    assert np.linalg.norm(np.asarray(followed.centers[0]) - (END + STEP)) < 1.0
    assert np.array_equal(followed.patches[0], taken_at_init)
    followed.carry(_frame(2 * STEP, 2), FAR)
    assert np.linalg.norm(np.asarray(followed.centers[0]) - (END + 2 * STEP)) < 1.0
    assert not np.array_equal(followed.patches[0], taken_at_init)


def test_the_mask_covers_the_look_alikes_only():
    followed = Distractors(_frame((0, 0), 0), [tuple(END), (60.0, 60.0)], POLICY)
    x, y = np.meshgrid(np.arange(0.0, 400.0, 4.0), np.arange(0.0, 320.0, 4.0))
    near = np.minimum(np.hypot(x - END[0], y - END[1]), np.hypot(x - 60.0, y - 60.0))
    hidden = followed.mask(x, y)
    assert np.array_equal(hidden, near < POLICY.mask_px) and hidden.any()


@pytest.mark.parametrize("tiles", [0, 2, 4])
def test_a_scan_at_init_must_be_centred_on_the_tip(tiles):
    with pytest.raises(ValueError, match="scan_tiles must be odd"):
        DistractorPolicy(scan_tiles=tiles)


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_the_wider_scan_keeps_the_re_detection_tiles_and_reaches_80_px_further():
    tracker = SiameseTracker(num_threads=1)
    narrow, wide = tracker._tile_centers((200.0, 300.0), 3), tracker._tile_centers((200.0, 300.0), 5)
    assert len(narrow) == 9 and len(wide) == 25 and set(narrow) <= set(wide)
    spacing = (tracker.policy.redetect_size - tracker.search_size) / 2  # 80 px
    assert {x for x, _ in wide} == {200.0 + k * spacing for k in (-2, -1, 0, 1, 2)}
    assert {y for _, y in wide} == {300.0 + k * spacing for k in (-2, -1, 0, 1, 2)}


def test_at_most_max_count_look_alikes_are_followed():
    centers = [(100.0 + 30 * i, 100.0) for i in range(POLICY.max_count + 2)]
    assert len(Distractors(_frame((0, 0), 0), centers, POLICY)) == POLICY.max_count


# The lost position held still, with a reach that grows by 15 px a lost frame: these runs test
# the mask, which matters where a held position lets the re-detection roam; with the default (the
# position carried by its surroundings, a reach growing by 5 px) the re-detection stays near the tip
HELD = dict(context_size=None, jump_growth_px=15.0)
VELOCITY_AND_HELD = dict(HELD, motion_context_size=None)


class _Track(NamedTuple):
    errors: np.ndarray  # centre error in the frames where the tip is visible
    on_catheter: int  # visible frames tracked (not lost) whose box lies within 8 px of the catheter's tip:
    # a lost tip's held position may pass near it without the track being taken there
    closest_px: float  # how near any followed distractor came to the tip
    at_init: list  # the distractors found at init
    tracker: SiameseTracker


def _track(case, policy=None, weights=None) -> _Track:
    visible = [i for i, seen in enumerate(case.visible) if seen]
    tracker = SiameseTracker(weights, num_threads=1, policy=policy)
    tracker.init(case.frames[visible[0]], case.boxes[visible[0]])
    at_init = list(tracker.distractors.centers) if tracker.distractors is not None else []
    errors, on_catheter, closest = [], 0, np.inf
    for index in range(visible[0] + 1, len(case.frames)):
        box, _ = tracker.update(case.frames[index])
        if tracker.distractors is not None:
            tip = np.asarray(case.boxes[index].center)
            closest = min([closest] + [float(np.hypot(*(np.asarray(c) - tip))) for c in tracker.distractors.centers])
        if case.visible[index]:
            errors.append(box.center_distance(case.boxes[index]))
            on_catheter += not tracker.lost and np.hypot(*(np.asarray(box.center) - case.distractors[index])) < 8
    return _Track(np.asarray(errors), on_catheter, closest, at_init, tracker)


def _catheter_known_px(track: _Track, case, start: int) -> float:
    """How near the nearest look-alike found at init lies to the catheter's tip (inf: none found)."""
    return min((float(np.hypot(*(np.asarray(c) - case.distractors[start]))) for c in track.at_init), default=np.inf)


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_a_run_the_network_alone_loses_to_the_catheters_tip_is_kept(one_network):
    # 11141 (held out from training): with the velocity prediction and a lost position held still,
    # one network (conftest) goes to the catheter's tip, 54 px from the tip at init, and stays there
    # for 81 frames (95 % failed); the catheter's tip, found at init, is masked while the tip is
    # lost, and the track never sits on it (5 % failed). 9920 and 11017, chosen before, stopped
    # showing it when the synthetic runs were made the same on every machine and the weights
    # retrained. Neither the shipped network nor the pair released before it changes a run of
    # 11100-11147 without the distractors
    case = generate_case(11141, frames=90)
    plain = _track(case, SearchPolicy(distractors=None, **VELOCITY_AND_HELD), one_network)
    track = _track(case, SearchPolicy(**VELOCITY_AND_HELD), one_network)
    assert (plain.errors > 5).mean() > 0.3 and plain.on_catheter >= 25
    assert (track.errors > 5).mean() < 0.2 and track.on_catheter == 0
    # the catheter's tip was one of the look-alikes found at init
    start = case.visible.index(True)
    assert _catheter_known_px(track, case, start) < 4.0


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_a_look_alike_on_the_tips_own_path_does_not_hide_the_tracked_tip():
    # 9630 (held out): the tip moves onto a point that scored like a tip at init (within 1 px of
    # it); the mask applies only while the tip is lost, so the tracked tip is not hidden there
    track = _track(generate_case(9630, frames=90), SearchPolicy(**HELD))
    assert track.closest_px < POLICY.mask_px
    assert (track.errors > 5).mean() < 0.02


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
@pytest.mark.parametrize("retake", [True, False], ids=["patch-taken-again", "patch-of-init"])
def test_a_patch_is_not_taken_again_while_it_holds_the_tip(retake):
    # 9745 (held out): with patches taken again, a look-alike seen at init comes within 30 px of
    # the tip (24 px) and its patch is then kept; the tip is kept (not a lost run: at most 5 %
    # failed frames). Followed by its patch of init, the look-alike stays over 40 px from the tip
    # (the patch taken again had slid toward it), and the tip is kept too. Before the synthetic
    # runs were made the same on every machine, taking the patch again there made the mask hide
    # the tip after a dark frame on one machine and changed nothing on another: the drawn test
    # above pins the rule itself
    policy = SearchPolicy(**HELD, distractors=replace(POLICY, retake_patch=retake))
    track = _track(generate_case(9745, frames=90), policy)
    if retake:
        assert track.closest_px < POLICY.min_separation_px
    else:
        assert track.closest_px > 40.0
    assert (track.errors > 5).mean() < 0.05


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_a_catheter_tip_followed_by_its_patch_of_init_does_not_take_a_lost_tip(averaged_network):
    # 30082 (held out), the network shipped at stops 26-37 (conftest): the catheter's tip is found at
    # init. Its patch taken again at each frame slides along the catheter, 13 px off its tip when the
    # tip is lost at frame 38; the 8 px mask misses it there, and at frame 39 the re-detection takes the
    # catheter's tip, 100 px from the tip, scoring 0.94, for the rest of the run. Followed by the patch
    # of init it is masked, and the lost tip is found again on the tip
    case = generate_case(30082, frames=90)
    start = case.visible.index(True)
    retaken = _track(case, SearchPolicy(distractors=replace(POLICY, retake_patch=True)), averaged_network)
    track = _track(case, SearchPolicy(), averaged_network)
    assert _catheter_known_px(track, case, start) < 4.0
    assert retaken.on_catheter >= 30 and (retaken.errors > 5).mean() > 0.4
    assert track.on_catheter == 0 and (track.errors > 5).mean() < 0.05


@pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")
def test_a_catheter_tip_beyond_the_re_detection_region_at_init_is_known_from_the_wider_scan(previous_network):
    # 50756, the network shipped before the average (conftest): at init the catheter's tip lies
    # 175 px from the tip, outside the re-detection region (3 x 3 crops, +-128 px). The tip is
    # hidden at frame 8; at frame 9 the re-detection around the held position, 118 px from the
    # catheter's tip by then, takes it (0.90) for the rest of the run. The scan of 5 x 5 crops at
    # init (+-208 px) knows it, and the searches made while the tip is lost ignore it
    case = generate_case(50756, frames=90)
    start = case.visible.index(True)
    narrow = _track(case, SearchPolicy(distractors=replace(POLICY, scan_tiles=3)), previous_network)
    wide = _track(case, SearchPolicy(distractors=replace(POLICY, scan_tiles=5)), previous_network)

    assert _catheter_known_px(narrow, case, start) > 100.0 and narrow.on_catheter >= 40 and (narrow.errors > 5).mean() > 0.8
    assert _catheter_known_px(wide, case, start) < 4.0 and wide.on_catheter == 0 and (wide.errors > 5).mean() < 0.25
