"""The runtime tracker with the shipped weights: follows a synthetic run, loses and finds the target
again, carries a lost one with its surroundings, keeps a template memory, answers 1024 px runs in their
own pixels, and takes its settings and confidence from the weights file."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch

from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.synthetic import generate_case
from tracker.builder import build_tracker
from tracker.models.config import Config
from tracker.models.siamese import build_model
from tracker.models.weights import DEFAULT_WEIGHTS, load_weights
from tracker.runtime import CONFIDENCE_FEATURES, SiameseTracker
from tracker.settings import TrackerSettings
from tracker.training.processing import crop_transform, warp_crop
from tracker.training.trainer import save_weights

pytestmark = pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")

SEED = 8801  # not a training seed (those are 10000 and up)
# A plainly exposed coil-tip run without look-alike clutter: the runtime's behaviour, not the generator's hardest draws
PLAIN = {"target": "wire_tip", "clutter": "none", "contrast": "none", "look": "fluoro", "dose": "high", "lag": "none",
         "compression": "none", "window": "matched"}


@pytest.fixture(scope="module")
def case():
    return generate_case(SEED, frames=40, size=512, families=PLAIN)


@pytest.fixture(scope="module")
def tracker():
    return SiameseTracker(num_threads=1)


def _errors(tracker, frames, boxes, visible):
    start = visible.index(True)
    tracker.init(frames[start], boxes[start])
    errors, confidences = [], []
    for index in range(start + 1, len(frames)):
        box, confidence = tracker.update(frames[index])
        confidences.append(confidence)
        if visible[index]:
            errors.append(box.center_distance(boxes[index]))
    return np.asarray(errors), np.asarray(confidences)


def test_shipped_weights_follow_a_synthetic_run_and_untrained_ones_do_not(case, tracker, tmp_path):
    errors, confidences = _errors(tracker, case.frames, case.boxes, list(case.visible))
    assert tracker.scale == 1.0  # a 512 px run is tracked as it is
    assert errors.size >= 10
    assert errors.mean() < 3.0 and (errors > 5).mean() < 0.1
    assert ((confidences >= 0) & (confidences <= 1)).all()
    torch.manual_seed(0)
    untrained = tmp_path / "untrained.pt"
    save_weights(untrained, build_model(), Config())
    untrained_errors, _ = _errors(SiameseTracker(str(untrained), num_threads=1), case.frames, case.boxes,
                                  list(case.visible))
    assert untrained_errors.mean() > 3.0


def test_loss_is_detected_and_the_tip_found_again_after_a_jump(case, tracker):
    visible = [i for i, v in enumerate(case.visible) if v]
    start = visible[0]
    frames = [case.frames[i] for i in range(start, start + 8)]
    boxes = [case.boxes[i] for i in range(start, start + 8)]
    blank = np.full_like(case.frames[0], int(np.median(case.frames[start])))
    frames += [blank] * 4
    boxes += [None] * 4
    shift = 40  # the tip comes back 40 px to the right: beyond the search window's usual reach
    for index in range(start + 8, start + 16):
        frames.append(np.roll(case.frames[index], shift, axis=1))
        boxes.append(case.boxes[index].translated(shift, 0) if case.visible[index] else None)
    tracker.init(frames[0], boxes[0])
    lost_flags, confidences, errors = [], [], []
    for index in range(1, len(frames)):
        box, confidence = tracker.update(frames[index])
        lost_flags.append(tracker.lost)
        confidences.append(confidence)
        errors.append(box.center_distance(boxes[index]) if boxes[index] is not None else None)
    during_blank = slice(7, 11)  # updates 8..11 are the blank frames
    # The confidence says the tip is gone (the stream's lost bar is 0.25), and the runtime is lost: on
    # the featureless frames (the case filter answers nothing there) or once the tip reappears out of
    # reach; either way it is found again within three frames of coming back.
    assert max(confidences[during_blank]) < 0.25
    assert not any(lost_flags[:7]) and min(confidences[:7]) > 0.8
    assert any(lost_flags[7:])
    after = [e for e in errors[14:] if e is not None]  # three frames to find it again
    assert after and np.mean(after) < 3.0


def _drifting_texture(frames: int, step: tuple[int, int], size: int = 256) -> np.ndarray:
    """Frames of a smooth random texture whose content moves ``step`` px per frame, as the
    heart moves the vessels and the wire round a tip."""
    import cv2

    rng = np.random.default_rng(4)
    margin = frames * max(abs(step[0]), abs(step[1])) + 1
    big = cv2.GaussianBlur(rng.normal(0.0, 1.0, (size + 2 * margin,) * 2).astype(np.float32), (0, 0), 3.0)
    big = np.clip(128 + big * (40 / big.std()), 0, 255).astype(np.uint8)
    return np.stack([big[margin - k * step[1]: margin - k * step[1] + size, margin - k * step[0]: margin - k * step[0] + size]
                     for k in range(frames)])


def test_a_lost_target_is_carried_along_with_its_surroundings():
    frames = _drifting_texture(8, step=(6, -4))
    never_found = {"lost_score": 1.01, "redetect_score": 1.01}  # no peak can be taken: lost throughout
    carried = SiameseTracker(num_threads=1, settings={**never_found, "context_size": 64})
    still = SiameseTracker(num_threads=1, settings={**never_found, "context_size": None})
    start = Box.from_center(128.0, 128.0, 12.0, 12.0)
    for each in (carried, still):
        each.init(frames[0], start)
    for k in range(1, len(frames)):
        box, confidence = carried.update(frames[k])
        assert carried.lost and confidence < 0.5  # the stream reports the lost state whatever the confidence
        assert box.center == pytest.approx((128.0 + 6 * k, 128.0 - 4 * k), abs=1.0)
        held, _ = still.update(frames[k])
        assert held.center == pytest.approx(start.center)  # without surroundings: held where it was lost
    flat = np.full_like(frames[0], 128)  # a featureless frame carries nothing
    before = carried.update(frames[-1])[0].center
    assert carried.update(flat)[0].center == pytest.approx(before)


def test_a_tracked_target_is_searched_where_its_surroundings_moved():
    """A texture moving 20 px a frame: the velocity prediction lags a frame behind, the surroundings'
    match does not; with either, the answer stays on the same point of the texture."""
    frames = _drifting_texture(6, step=(20, 0))
    start = Box.from_center(100.0, 128.0, 12.0, 12.0)
    followed = SiameseTracker(num_threads=1, settings={"lost_score": 0.0, "window_influence": 0.9})
    followed.init(frames[0], start)
    for k in range(1, len(frames)):
        box, _ = followed.update(frames[k])
        assert box.center[0] == pytest.approx(100.0 + 20 * k, abs=3.0)


def test_the_template_memory_blends_the_views_it_is_shown(case):
    """Remembered views enter the template by ``memory_weight``: at 0 they change nothing, otherwise
    the answers are those of the blended template; remembering needs an init first. (They also enter
    the case filter, off here: test_the_case_filter_answers_to_this_cases_target_not_a_lookalike_beside_it.)"""
    start = list(case.visible).index(True)
    later = next(i for i in range(start + 10, len(case.frames)) if case.visible[i])
    wrong_view = Box.from_center(40.0, 40.0, 12.0, 12.0)  # background, not the tip
    answers = {}
    for weight in (0.0, 0.5):
        for remembered in (False, True):
            each = SiameseTracker(num_threads=1, settings={"memory_weight": weight, "case_weight": 0.0})
            each.init(case.frames[start], case.boxes[start])
            if remembered:
                each.remember(case.frames[later], wrong_view)
            answers[(weight, remembered)] = [each.update(frame) for frame in case.frames[start + 1:start + 6]]
    assert answers[(0.0, True)] == answers[(0.0, False)]
    assert answers[(0.5, True)] != answers[(0.5, False)]
    with pytest.raises(RuntimeError):
        SiameseTracker(num_threads=1).remember(case.frames[0], case.boxes[0])


def test_onnxruntime_runs_the_crops_on_cpu_and_answers_as_pytorch_does(case, tracker):
    assert tracker.backend == "onnxruntime"  # the CPU default
    eager = SiameseTracker(num_threads=1, backend="torch")
    assert eager.backend == "torch" and eager.model_version == tracker.model_version
    start = list(case.visible).index(True)
    for each in (tracker, eager):
        each.init(case.frames[start], case.boxes[start])
    apart = []
    for frame in case.frames[start + 1:]:
        (box, confidence), (expected, expected_confidence) = tracker.update(frame), eager.update(frame)
        apart.append((box.center_distance(expected), abs(confidence - expected_confidence)))
        assert tracker.lost == eager.lost
    # The maps agree to about 1e-5, so the answers agree to the digit, except where two cells of the
    # search tie that closely and each backend takes another: neighbours a few hundredths of a px apart.
    ties = [(px, conf) for px, conf in apart if px >= 1e-3 or conf >= 1e-4]
    assert len(ties) <= 1 and all(px < 0.1 and conf < 0.01 for px, conf in ties), ties


def test_a_network_without_an_onnx_form_runs_in_pytorch(tmp_path):
    config = Config()
    config.model.correlation = "fft"  # torch.fft: no ONNX form
    weights = tmp_path / "fft.pt"
    save_weights(weights, build_model(config.model), config)
    assert SiameseTracker(str(weights), num_threads=1).backend == "torch"
    with pytest.raises(ValueError, match="dft"):
        SiameseTracker(str(weights), num_threads=1, backend="onnxruntime")
    with pytest.raises(ValueError, match="backend"):
        SiameseTracker(num_threads=1, backend="tensorrt")


def test_version_builder_and_bad_use(tracker, tmp_path):
    assert re.fullmatch(r"siamese-light-[0-9a-f]{12}", tracker.model_version)
    assert tracker.calibration and tracker.calibration["method"] == "logistic"
    assert tracker.calibrate(0.9) > tracker.calibrate(0.1)
    built = build_tracker("siamese")
    assert isinstance(built, SiameseTracker) and built.model_version == tracker.model_version
    fresh = SiameseTracker(num_threads=1)
    with pytest.raises(RuntimeError):
        fresh.update(np.zeros((64, 64), np.uint8))
    with pytest.raises(ValueError):
        fresh.init(np.zeros((64, 64), np.float32), Box(10, 10, 22, 22))
    with pytest.raises(BadInputError):
        SiameseTracker(weights=str(tmp_path / "missing.pt"))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(BadInputError):
        SiameseTracker(weights=str(tmp_path / "junk.pt"))


def test_settings_come_from_the_weights_file_and_a_change_is_said(tmp_path):
    """The runtime's settings are those saved beside the confidence; a code default does not reach a
    file that names the setting, an override is applied and reported, an unknown one is an error."""
    state = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    state["settings"] = {**TrackerSettings().to_dict(), "window_influence": 0.25, "refine_size": None}
    weights = tmp_path / "w.pt"
    torch.save(state, weights)
    loaded = SiameseTracker(str(weights), num_threads=1)
    assert loaded.settings.window_influence == 0.25 and loaded.settings.refine_size is None
    assert not loaded.settings_changed
    changed = SiameseTracker(str(weights), num_threads=1, settings={"window_influence": "0.4"})
    assert changed.settings.window_influence == 0.4 and changed.settings_changed
    with pytest.raises(KeyError, match="no_such_rule"):
        SiameseTracker(str(weights), num_threads=1, settings={"no_such_rule": 1})
    state["settings"] = {"no_such_rule": 1}
    torch.save(state, tmp_path / "bad.pt")
    with pytest.raises(BadInputError, match="tracker settings"):
        load_weights(tmp_path / "bad.pt")


def test_the_shipped_card_names_the_settings_and_confidence_the_file_holds():
    card = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    loaded = load_weights(None)
    assert card["sha256"] == loaded.sha256 and card["model_version"].endswith(loaded.sha256[:12])
    assert card["calibration"] == loaded.calibration
    assert TrackerSettings.from_dict(card["settings"]) == loaded.settings


def test_a_1024_px_run_is_tracked_at_the_working_scale_and_answered_in_its_own_pixels():
    """The network and the lengths are set for 512 px frames: a 1024 px run is shrunk to 512 px
    before tracking, and each answer refined in the native pixels (pooled over a few runs: on one
    run the refinement may lose a fraction of a pixel that it wins on others)."""
    shrunk = SiameseTracker(num_threads=1)
    unrefined = SiameseTracker(num_threads=1, settings={"refine_size": None})
    errors, unrefined_errors = [], []
    for seed in range(9700, 9704):
        case = generate_case(seed, frames=40, size=1024, families=PLAIN)
        visible = list(case.visible)
        errors.append(_errors(shrunk, case.frames, case.boxes, visible)[0])
        unrefined_errors.append(_errors(unrefined, case.frames, case.boxes, visible)[0])
        assert shrunk.scale == 2.0
    errors, unrefined_errors = np.concatenate(errors), np.concatenate(unrefined_errors)
    assert errors.size >= 120 and (errors > 5).mean() < 0.1
    assert np.median(unrefined_errors) > np.median(errors)  # half the pixels without the refinement


def test_the_confidence_weighs_how_much_the_answer_looks_like_the_init_target(case, tracker):
    """The network scores any device end highly; the init frame's pixels tell a look-alike apart."""
    assert tracker.calibration["features"] == list(CONFIDENCE_FEATURES)
    assert tracker.calibrate(0.9, 0.1, 0.9) > tracker.calibrate(0.9, 0.1, 0.1)
    assert tracker.calibrate(0.9, 0.1, 0.9) > tracker.calibrate(0.3, 0.1, 0.9)
    start = list(case.visible).index(True)
    frame, box = case.frames[start], case.boxes[start]
    tracker.init(frame, box)
    _, same = tracker.update(frame)
    assert tracker.last_likeness > 0.95 and 0.0 <= tracker.last_rival < tracker.last_score
    erased = frame.copy()
    x0, y0, x1, y1 = (int(round(v)) for v in box.as_list())
    erased[y0 - 6:y1 + 6, x0 - 6:x1 + 6] = np.random.default_rng(0).integers(100, 140, (y1 - y0 + 12, x1 - x0 + 12))
    tracker.init(frame, box)
    _, gone = tracker.update(erased)  # the tip is gone: wherever the answer lies, it looks less like it
    assert tracker.last_likeness < 0.9 and gone < same


def test_a_platt_fit_of_an_older_weights_file_still_gives_its_confidence(tmp_path):
    weights = tmp_path / "platt.pt"
    save_weights(weights, build_model(), Config())
    state = torch.load(weights, weights_only=True)
    state["calibration"] = {"method": "platt", "a": 2.0, "b": -1.0}
    torch.save(state, weights)
    tracker = SiameseTracker(str(weights), num_threads=1)
    assert tracker.calibrate(0.5, rival=0.9, likeness=-1.0) == pytest.approx(1.0 / (1.0 + np.exp(1.0)))


def test_a_lost_target_is_looked_for_a_few_crops_a_frame_and_the_whole_scan_in_turn(case):
    """A lost frame searches the scan's centre and ``redetect_crops - 1`` of its ring, so its cost
    stays bounded; over four lost frames every crop of the 3 x 3 scan has been searched."""
    # Any peak loses the target and none takes it back: the scan runs on every lost frame.
    tracker = SiameseTracker(num_threads=1, settings={"redetect_crops": 3, "lost_score": 1.0, "redetect_score": 1.0})
    start = list(case.visible).index(True)
    tracker.init(case.frames[start], case.boxes[start])
    searched = []
    search = tracker._search
    tracker._search = lambda frame, center, size, influence, template=None: (
        searched.append((round(center[0] - tracker.held_center[0]), round(center[1] - tracker.held_center[1])))
        or search(frame, center, size, influence, template))
    blank = np.full_like(case.frames[start], 128)
    per_frame = []
    for _ in range(6):
        searched.clear()
        tracker.update(blank)
        per_frame.append(list(searched))
    assert tracker.lost and [len(crops) for crops in per_frame] == [1, 4, 4, 4, 4, 4]  # the track search, then 3
    scan = {offset for crops in per_frame[1:5] for offset in crops[1:]}
    spacing = (tracker.settings.redetect_size - tracker.settings.search_size) / 2
    assert scan == {(round(dx * spacing), round(dy * spacing)) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


def _with_lookalike(frame: np.ndarray, box: Box, offset: tuple[int, int]) -> np.ndarray:
    """``frame`` with the target's patch, turned upside down, pasted ``offset`` px away: another
    device end of the same size and contrast, a different look."""
    x0, y0, x1, y1 = (int(round(v)) for v in box.as_list())
    x0, y0, x1, y1 = x0 - 3, y0 - 3, x1 + 3, y1 + 3
    copy = frame.copy()
    copy[y0 + offset[1]:y1 + offset[1], x0 + offset[0]:x1 + offset[0]] = frame[y0:y1, x0:x1][::-1]
    return copy


def test_the_case_filter_answers_to_this_cases_target_not_a_lookalike_beside_it(case):
    """Fitted on the init frame with a look-alike beside the target, the filter answers to the target
    and not to the look-alike on a later frame; with trusted frames remembered it is fitted again."""
    tracker = SiameseTracker(num_threads=1, settings={"case_weight": 1.0})
    offset = (24, 0)
    visible = [i for i, seen in enumerate(case.visible) if seen]
    start, later = visible[0], visible[6]
    tracker.init(_with_lookalike(case.frames[start], case.boxes[start], offset), case.boxes[start])
    initial = tracker._case_filter
    assert initial is not None
    frame, (x, y) = _with_lookalike(case.frames[later], case.boxes[later], offset), case.boxes[later].center
    crop_center = (float(round(x)) - 12.0, float(round(y)))  # both the target and the look-alike inside
    matrix = crop_transform(crop_center, tracker.settings.search_size)
    crop = warp_crop(frame, matrix, tracker.settings.search_size)
    with torch.inference_mode():
        answer = initial.response(tracker.network.features(torch.from_numpy(crop)[None, None]))

    def near(px, py):  # the answer's best within a cell of crop point (px, py)
        row, col = round(py / tracker.stride), round(px / tracker.stride)
        return answer[row - 1:row + 2, col - 1:col + 2].max()

    tx, ty = x + matrix[0, 2], y + matrix[1, 2]
    assert near(tx, ty) > 0.5
    assert near(tx + offset[0], ty + offset[1]) < 0.5 * near(tx, ty)
    tracker.remember(case.frames[visible[3]], case.boxes[visible[3]])
    tracker.update(case.frames[visible[1]])
    assert tracker._case_filter is not initial and 0.0 <= tracker.last_case <= 1.0


def test_a_lost_frame_does_not_search_its_scans_centre_twice(case):
    """The scan's centre is where the lost frame's search already looked: its maps are reused."""
    tracker = SiameseTracker(num_threads=1, settings={"redetect_crops": 3, "lost_score": 1.0, "redetect_score": 1.0})
    start = list(case.visible).index(True)
    tracker.init(case.frames[start], case.boxes[start])
    network = tracker._inference(tracker.settings.mirror_average)
    crops = []
    track = network.track
    network.track = lambda template, x: crops.append(x) or track(template, x)
    noise = np.random.default_rng(1).integers(0, 256, case.frames[start].shape, dtype=np.uint8)  # no two crops alike
    per_frame = []
    try:
        for _ in range(4):
            crops.clear()
            tracker.update(noise)
            per_frame.append(len(crops))
    finally:
        network.track = track
    assert tracker.lost and per_frame == [1, 3, 3, 3]  # the track search; then it and two of the ring
