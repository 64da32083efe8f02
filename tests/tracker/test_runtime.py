"""The runtime tracker with the shipped weights: follows a synthetic run, detects loss and
re-detects, forward-backward consistency, calibrated confidence, version."""

from __future__ import annotations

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
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.runtime import SearchPolicy, SiameseTracker
from tracker.training.trainer import save_weights

pytestmark = pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")

SEED = 8800  # not a training seed (those are 10000 and up)
# The network alone, without its mirror image. The runs of the mechanism tests below were chosen where
# the search of their time, which had no mirror average (on since stop 35), loses the tip without the
# mechanism; with the mirror average most of them are no longer lost either way, so those tests pin it
# off on both sides (tracker/weights/HISTORY.md, stop 35).
ALONE = dict(mirror_average=False)


@pytest.fixture(scope="module")
def case():
    return generate_case(SEED, frames=40, size=512)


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


def test_the_answers_can_keep_where_the_reader_put_the_box_on_the_tip(case, tracker):
    """A reader who centres boxes 3 px to the right of where the training boxes sat on the tip:
    asked to, the tracker measures on the init frame the part of it the network does not follow
    (the network answers "a tip" more than "this template") and keeps it in every answer."""
    shifted = [Box(b.x1 + 3.0, b.y1, b.x2 + 3.0, b.y2) for b in case.boxes]
    visible = list(case.visible)
    keeping = SiameseTracker(num_threads=1, policy=SearchPolicy(**ALONE, box_offset_max_px=4.0))
    kept, _ = _errors(keeping, case.frames, shifted, visible)
    assert 1.0 < keeping.box_offset[0] < 3.5 and abs(keeping.box_offset[1]) < 1.0
    ignoring = SiameseTracker(num_threads=1, policy=SearchPolicy(**ALONE))  # the default: off
    ignored, _ = _errors(ignoring, case.frames, shifted, visible)
    assert ignoring.box_offset == (0.0, 0.0)
    # medians kept / ignored: 0.41 / 1.15 px with the shipped weights; the network before them needed
    # a bar of 1.2 px on the ignored median, which the kept offset must now halve
    assert np.median(kept) < 0.8 and np.median(ignored) > max(1.0, 2 * np.median(kept))


def _with_label_offset(path, offset):
    """The shipped weights, stored as having learnt labels ``offset`` px up-left of the tip (None: a
    file written before the entry existed)."""
    state = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    state["config"]["train"].pop("label_offset_px", None)
    if offset is not None:
        state["config"]["train"]["label_offset_px"] = offset
    torch.save(state, path)
    return str(path)


def test_answers_are_in_pixel_corners_whatever_convention_the_network_learnt(case, tmp_path):
    """A network that learnt the synthetic labels of before stop 37 (half a pixel up-left of the drawn
    tip) tracks in its own convention and answers in pixel corners: the same network stored as having
    learnt corner labels, given the box moved back by that half pixel, makes the same track, moved back."""
    legacy = SiameseTracker(_with_label_offset(tmp_path / "legacy.pt", None), num_threads=1)
    corners = SiameseTracker(_with_label_offset(tmp_path / "corners.pt", 0.0), num_threads=1)
    assert legacy.label_offset_px == 0.5 and corners.label_offset_px == 0.0
    start = list(case.visible).index(True)
    legacy.init(case.frames[start], case.boxes[start])
    corners.init(case.frames[start], case.boxes[start].translated(-0.5, -0.5))
    for frame in case.frames[start + 1:start + 16]:
        (answer, confidence), (theirs, their_confidence) = legacy.update(frame), corners.update(frame)
        assert confidence == their_confidence
        assert np.allclose(answer.as_list(), theirs.translated(0.5, 0.5).as_list(), atol=1e-4)
    # a network trained now learnt corner labels, and its file says so
    trained = tmp_path / "trained.pt"
    save_weights(trained, build_model(), Config())
    assert SiameseTracker(str(trained), num_threads=1).label_offset_px == 0.0


def test_loss_is_detected_and_the_tip_found_again_after_a_jump(case, tracker):
    visible = [i for i, v in enumerate(case.visible) if v]
    start = visible[0]
    frames = [case.frames[i] for i in range(start, start + 8)]
    boxes = [case.boxes[i] for i in range(start, start + 8)]
    blank = np.full_like(case.frames[0], int(np.median(case.frames[start])))
    frames += [blank] * 4
    boxes += [None] * 4
    shift = 40  # the tip comes back 40 px to the right: outside the usual search window's reach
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
    assert all(lost_flags[during_blank]) and max(confidences[during_blank]) < 0.3
    assert not any(lost_flags[:7]) and min(confidences[:7]) > max(confidences[during_blank])
    after = [e for e in errors[13:] if e is not None]  # two frames to find it again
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
    never_found = dict(lost_score=1.01, redetect_accept=1.01)  # no peak can be taken: lost throughout
    carried = SiameseTracker(num_threads=1, policy=SearchPolicy(**never_found, context_size=64))
    still = SiameseTracker(num_threads=1, policy=SearchPolicy(**never_found, context_size=None))  # held still
    start = Box.from_center(128.0, 128.0, 12.0, 12.0)
    for tracker in (carried, still):
        tracker.init(frames[0], start)
    for k in range(1, len(frames)):
        box, confidence = carried.update(frames[k])
        assert carried.lost and confidence < 0.3
        assert box.center == pytest.approx((128.0 + 6 * k, 128.0 - 4 * k), abs=1.0)
        held, _ = still.update(frames[k])
        assert held.center == pytest.approx(start.center)  # without surroundings: held where it was lost
    # a featureless frame carries nothing: the position stays where it was
    flat = np.full_like(frames[0], 128)
    before = carried.update(frames[-1])[0].center
    assert carried.update(flat)[0].center == pytest.approx(before)
    assert carried.update(flat)[0].center == pytest.approx(before)


def test_forward_backward_between_two_confirmed_frames(case, tracker):
    visible = [i for i, v in enumerate(case.visible) if v]
    start, end = visible[0], visible[0] + 10
    estimates = tracker.forward_backward(case.frames, start, case.boxes[start], end, case.boxes[end])
    assert [e.frame for e in estimates] == list(range(start, end + 1))
    assert estimates[0].box == case.boxes[start] and estimates[-1].box == case.boxes[end]
    disagreements = [e.disagreement_px for e in estimates]
    assert np.median(disagreements) < 3.0
    blended = [e.box.center_distance(case.boxes[e.frame]) for e in estimates if case.visible[e.frame]]
    assert np.mean(blended) < 3.0
    assert all(0.0 <= e.confidence <= 1.0 for e in estimates)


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
    # The maps agree to about 1e-5, so the answers agree to the digit, except where two cells of the search
    # tie that closely and each backend takes another: two neighbours that answer the same tip, a few
    # hundredths of a pixel apart (frame 37 of this run, 0.034 px, with the network of stop 38).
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
    assert tracker.calibration and tracker.calibration["method"] == "platt"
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


def test_the_shipped_confidence_is_fitted_on_the_releases_calibration_runs_and_its_card_agrees():
    """The weights' Platt fit is the one ``benchmarks.release`` makes (``make weights`` must write the
    same file), on runs that are neither training scenes (seeds 10000 + 1000 x S + i, S < 40) nor the
    release's evaluation or selection runs, and the card beside the weights names the same fit."""
    import json

    from benchmarks.evaluate import seed_span
    from benchmarks.release import CALIBRATION_SEEDS, EVALUATION_SEEDS, SELECTION_SEEDS

    tracker = SiameseTracker(num_threads=1)
    calibration = tracker.calibration
    # The file shipped at stop 30 lists the seeds; a release or recalibration since stop 31 writes FIRST:LAST.
    assert calibration["seeds"] in (CALIBRATION_SEEDS, seed_span(CALIBRATION_SEEDS))
    assert not set(CALIBRATION_SEEDS) & set(EVALUATION_SEEDS + SELECTION_SEEDS)
    assert all(not 10000 <= seed < 50000 for seed in CALIBRATION_SEEDS)
    assert calibration["samples"] > 10000 and calibration["positive_rate"] < 0.99  # enough wrong answers to fit
    card = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    assert card["calibration"] == calibration and tracker.model_version.endswith(card["sha256"][:12])
    assert card["model_version"] == tracker.model_version


def test_a_recalibration_refits_the_shipped_confidence_and_keeps_the_rest_of_the_card(tmp_path):
    import json

    from benchmarks.release import main, recalibrate

    weights = tmp_path / "default.pt"
    weights.write_bytes(DEFAULT_WEIGHTS.read_bytes())
    before = json.loads(DEFAULT_WEIGHTS.with_suffix(".json").read_text())
    weights.with_suffix(".json").write_text(json.dumps(before))
    card = recalibrate(weights, frames=20, seeds=[SEED, SEED + 1, SEED + 2], evaluation_seeds=[SEED + 3],
                       mirror_seeds=[SEED + 4, SEED + 5])
    tracker = SiameseTracker(str(weights), num_threads=1)
    assert tracker.calibration == card["calibration"] and card["calibration"]["seeds"] == f"{SEED}:{SEED + 3}"
    # the mirror average's offset is fitted first, on its own runs, and the tracker takes it
    mirror = card["calibration"]["mirror_offset"]
    assert mirror["seeds"] == f"{SEED + 4},{SEED + 5}" and mirror["crops"] >= 5
    assert tracker.mirror_offset_px == card["calibration"]["mirror_offset_px"] == mirror["offset_px"] != 0.0
    assert card["model_version"] == tracker.model_version != before["model_version"]
    assert card["held_out"]["seeds"] == [SEED + 3]
    assert json.loads(weights.with_suffix(".json").read_text()) == card
    assert card["members"] == before["members"] and card["release_command"] == before["release_command"]
    assert card["recalibrated"]["command"] == f"python -m benchmarks.release --recalibrate {weights} --mirror-offset"
    for argv in (["--recalibrate", str(weights), "--run", str(tmp_path)],  # one or the other
                 ["--recalibrate", str(tmp_path / "missing.pt")], []):
        with pytest.raises(SystemExit) as refused:
            main(argv)
        assert refused.value.code == 2


def test_release_ships_the_runs_that_lose_the_tip_least(tmp_path):
    from benchmarks.release import main, select_runs

    untrained, shipped = tmp_path / "untrained", tmp_path / "shipped"
    untrained.mkdir(), shipped.mkdir()
    torch.manual_seed(0)
    save_weights(untrained / "model.pt", build_model(), Config())
    (shipped / "model.pt").write_bytes(DEFAULT_WEIGHTS.read_bytes())
    chosen, candidates = select_runs([untrained, shipped], 1, [SEED, SEED + 1], frames=20)
    assert chosen == [shipped]
    assert [c["run"] for c in candidates] == [str(untrained), str(shipped)]
    assert candidates[1]["failure_rate"] < candidates[0]["failure_rate"]
    assert candidates[0]["lost_runs"] >= 1
    both, _ = select_runs([untrained, shipped], 2, [SEED], frames=20)
    assert both == [shipped, untrained]  # best first
    for members in ("0", "3"):  # more members than runs, or none, is refused before any work
        with pytest.raises(SystemExit) as refused:
            main(["--run", str(untrained), "--run", str(shipped), "--members", members, "--out", str(tmp_path / "w.pt")])
        assert refused.value.code == 2 and not (tmp_path / "w.pt").exists()


def test_the_cards_training_command_names_every_value_that_differs_from_the_recipe():
    """The card's ``tiptrack train`` line, read back by the command's own parser, gives the run's
    config: a changed default (here the runs' length and the neck's width) is written out."""
    import shlex

    from app.cli import build_parser
    from app.commands.train import build_config
    from benchmarks.release import training_command

    config = Config()
    config.merge({"train.synthetic_frames": 90, "train.seed": 6, "model.neck_channels": 48,
                  "train.lr": 0.01, "train.synthetic_cases": 128})
    command = training_command("runs/f90-s6", {"config": config.to_dict()})
    assert "--config train.synthetic_frames=90" in command and "--seed 6" in command
    words = shlex.split(command)
    assert words[:2] == ["tiptrack", "train"]
    args = build_parser().parse_args(words[1:])
    rebuilt = build_config(args)
    rebuilt.train.synthetic_cases = args.synthetic
    assert rebuilt.to_dict() == config.to_dict()
    plain = training_command("runs/n128-s2", {"config": Config().to_dict()})
    assert "--config" not in plain and "--init" not in plain
    # a fine-tune names the weights it started from
    tuned = training_command("runs/ft-s9", {"config": Config().to_dict(),
                                            "initialised_from": {"weights": "runs/n128-s2/model.pt", "sha256": "0"}})
    assert build_parser().parse_args(shlex.split(tuned)[1:]).init == "runs/n128-s2/model.pt"


def test_a_1024_px_run_is_tracked_at_the_working_scale_and_answered_in_its_own_pixels():
    """The network and the search's lengths are set for 512 px frames (a tip moves up to ~22 px
    a frame there). A 1024 px run, where everything is twice as large and twice as fast, is
    shrunk to 512 px before tracking, and each answer refined in the native pixels; at native
    resolution the same run is lost with the velocity prediction and a position held still."""
    case = generate_case(9700, frames=90, size=1024)
    visible = list(case.visible)
    shrunk = SiameseTracker(num_threads=1)
    errors, _ = _errors(shrunk, case.frames, case.boxes, visible)
    assert shrunk.scale == 2.0 and shrunk.refined > 0.5 * errors.size
    assert errors.size >= 60 and errors.mean() < 4.0 and (errors > 5).mean() < 0.05
    assert np.median(errors) < 1.0  # refined in the native pixels
    unrefined = SiameseTracker(num_threads=1, policy=SearchPolicy(refine_size=None))
    unrefined_errors, _ = _errors(unrefined, case.frames, case.boxes, visible)
    # half the pixels: the median error more than doubles (0.36 -> 0.93 px with the network of stop 38; the
    # one before, trained on labels half a pixel off, went 0.50 -> 1.37)
    assert unrefined.refined == 0 and np.median(unrefined_errors) > 2 * np.median(errors)
    # at native resolution with the velocity prediction and a lost position held still (the
    # surroundings' motion holds this run at native resolution too, at half the speed)
    native = SiameseTracker(num_threads=1, policy=SearchPolicy(working_size=None, motion_context_size=None,
                                                               context_size=None, jump_growth_px=15.0))
    native_errors, _ = _errors(native, case.frames, case.boxes, visible)
    assert native.scale == 1.0
    assert (native_errors > 5).mean() > 0.3


def test_a_hidden_tip_is_not_drifted_onto_a_weak_peak_beside_it(one_network):
    """11046 (held out): frames 35-42 hide the tip. At frame 40 one network's (conftest) peak scores
    0.46 and lies 12 px from the tip; taken, it puts the track 12-21 px off by frame 43, then on the coil's
    other end and on a look-alike 80 px away for the rest of the run while the distractors took
    their patches again (38 % failed frames; 16 % since they keep their patches of init). A weak
    peak that far from where the surroundings moved is not taken: the answer follows the
    surroundings there, and the track stays on the tip through the frames after the hidden ones
    (43-52; unchecked, 8 of them fail). Later, at frames 64-68, this network loses the tip again
    whether checked or not: since stop 22 (``redetect_accept`` 0.6) it scores the refound tip
    0.5-0.6 at frames 66-67 and is not taken back until 69 (9 % failed frames in all; 4 % at 0.5).
    (The shipped network, trained on 128 runs, fails 5 % of this run with the check or without it;
    the pair released before it 51 % with it and 38 % without.)"""
    case = generate_case(11046, frames=90, size=512)
    visible = list(case.visible)
    assert not any(visible[35:43])
    scored = [index for index, seen in enumerate(visible) if seen][1:]  # the frames _errors scores
    after_hidden = [k for k, index in enumerate(scored) if 43 <= index <= 52]
    checked = SiameseTracker(one_network, num_threads=1, policy=SearchPolicy(**ALONE))
    errors, _ = _errors(checked, case.frames, case.boxes, visible)
    assert checked.followed_surroundings >= 1
    unchecked = SiameseTracker(one_network, num_threads=1, policy=SearchPolicy(**ALONE, weak_score=None))
    unchecked_errors, _ = _errors(unchecked, case.frames, case.boxes, visible)
    assert unchecked.followed_surroundings == 0
    assert not (errors[after_hidden] > 5).any()
    assert (unchecked_errors[after_hidden] > 5).sum() >= 5
    assert (errors > 5).mean() < 0.12 and (unchecked_errors > 5).mean() > 0.2


def test_a_weak_peak_where_the_surroundings_give_no_match_is_held_to_the_prediction(averaged_network):
    """166239 (of stop 32's screen), the network shipped at stops 26-37 (conftest): frames 6 and 7 are too
    dark to show the tip, and the 64 px around the track give no match there, so the weak-peak check had
    nothing to hold a peak to.
    Unchecked, the track moves onto peaks of 0.42 and 0.53, 10 and 31 px off, is declared lost at frame 8
    and re-detected at frame 9 on a look-alike 63 px away (0.91), where it stays for 28 frames. Held to the
    prediction at frame 6 (``weak_reach_without_match``), it is back on the tip at frame 8 and fails no
    frame of the run. (Off by default: on 1000 fresh runs it failed more frames; tracker/weights/HISTORY.md.)"""
    case = generate_case(166239, frames=90, size=512)
    visible = list(case.visible)
    assert visible[:8] == [True] * 6 + [False] * 2
    held = SiameseTracker(averaged_network, num_threads=1,
                          policy=SearchPolicy(**ALONE, weak_reach_without_match=True))
    errors, _ = _errors(held, case.frames, case.boxes, visible)
    assert held.followed_surroundings >= 1
    unheld = SiameseTracker(averaged_network, num_threads=1,
                            policy=SearchPolicy(**ALONE, weak_reach_without_match=False))
    unheld_errors, _ = _errors(unheld, case.frames, case.boxes, visible)
    assert unheld.followed_surroundings == 0
    assert (errors > 5).sum() == 0
    assert (unheld_errors > 5).sum() >= 20


def test_a_fast_tip_is_followed_where_its_surroundings_moved(one_network):
    """9731 (held out): at frames 9-11 the heartbeat moves the tip 12, 21 and 19 px. A window
    centred on the constant-velocity prediction lies behind it, and one network's (conftest) track goes to the coil's
    other end, 24-30 px off, and stays there; centred where the 64 px around the last position
    moved to, it stays on the tip. (11006 and 9631, chosen before, stopped showing it when the
    synthetic runs were made the same on every machine, and the weights retrained. The shipped
    network fails 25 % of this run with the motion context or without it; the pair released
    before it 21 % without and 5 % with.)"""
    case = generate_case(9731, frames=90, size=512)
    visible = list(case.visible)
    steps = np.hypot(*np.diff(case.tip_points, axis=0).T)
    assert steps[9] > 18 and steps[10] > 15  # frames 10 and 11
    scored = np.asarray([i for i in range(visible.index(True) + 1, len(visible)) if visible[i]])
    errors, _ = _errors(SiameseTracker(one_network, num_threads=1), case.frames, case.boxes, visible)
    velocity = SiameseTracker(one_network, num_threads=1, policy=SearchPolicy(motion_context_size=None))
    velocity_errors, _ = _errors(velocity, case.frames, case.boxes, visible)
    after = (scored >= 9) & (scored <= 36)
    assert (errors[after] > 5).sum() == 0
    assert (velocity_errors[after] > 5).mean() > 0.6


def test_a_lost_tip_that_moved_beyond_the_reach_is_found_again_by_a_strong_peak(previous_network):
    """10017 (held out), the network shipped before the average (conftest): from frame 40 the
    track slides onto the coil's other end and is declared lost at frame 48; at frame 50 the tip
    has moved on 52 px from the held position, beyond the reach, and the re-detection scores it
    0.94. A peak that strong is taken while the target is lost (``lost_jump_score``, 0.90) and the
    track stays on the tip to the run's end; refused as before (0.97, the tracked frames' bar), a
    weak look-alike in reach takes it instead, and the track comes back only at frame 56, walked
    from a refound coil's end (``refind_coil_end``)."""
    case = generate_case(10017, frames=90, size=512)
    visible = list(case.visible)
    scored = np.asarray([i for i in range(visible.index(True) + 1, len(visible)) if visible[i]])
    after = (scored >= 50) & (scored <= 60)
    tracker = SiameseTracker(previous_network, num_threads=1, policy=SearchPolicy(**ALONE))
    errors, _ = _errors(tracker, case.frames, case.boxes, visible)
    strict = SiameseTracker(previous_network, num_threads=1, policy=SearchPolicy(**ALONE, lost_jump_score=0.97))
    strict_errors, _ = _errors(strict, case.frames, case.boxes, visible)
    assert after.sum() >= 8
    assert (errors[after] < 2.0).all()
    assert (strict_errors[(scored >= 50) & (scored <= 55)] > 5).all()


def _errors_and_coil_end(tracker, case, visible):
    """``_errors``' centre errors, and how many scored frames answer within 8 px of the coil's
    proximal end, from one pass over the run."""
    start = visible.index(True)
    tracker.init(case.frames[start], case.boxes[start])
    errors, on_coil_end = [], 0
    for index in range(start + 1, len(case.frames)):
        box, _ = tracker.update(case.frames[index])
        if visible[index]:
            errors.append(box.center_distance(case.boxes[index]))
            on_coil_end += np.hypot(*(np.asarray(box.center) - case.coil_ends[index])) < 8
    return np.asarray(errors), on_coil_end


def test_the_coils_proximal_end_does_not_take_a_tracked_tip():
    """9731 (held out), shipped weights: from frame 47 the network scores the coil's proximal end
    0.8-0.96 and the tip 0.5; without the mask the track jumps there, the walk brings it back, it
    jumps again, 22 of 87 frames off by more than 5 px. Ignoring the cells at that end (walked from
    the last tip, carried to the prediction) keeps every frame on the tip."""
    case = generate_case(9731, frames=90, size=512)
    visible = list(case.visible)
    tracker = SiameseTracker(num_threads=1)
    errors, on_coil_end = _errors_and_coil_end(tracker, case, visible)
    assert tracker.coil_end_offset is not None and tracker.coil_end_masked > 0
    assert (errors > 5).sum() == 0
    unmasked = SiameseTracker(num_threads=1, policy=SearchPolicy(coil_end_mask_px=None))
    unmasked_errors, unmasked_on_coil_end = _errors_and_coil_end(unmasked, case, visible)
    assert (unmasked_errors > 5).sum() >= 15
    assert unmasked_on_coil_end >= 10
    assert on_coil_end == 0


def test_a_lost_tip_refound_at_the_coils_proximal_end_is_moved_to_its_tip(previous_network):
    """9943 (held out), the network shipped before the average (conftest): the tip is lost at
    frame 49 and the coil's proximal end, 76 px from the held position, scores 0.92 at frame 50,
    while the network scores the tip 0.2.
    Taken as it is, the track stays on that end to the run's end (42 of 85 frames off); the coil
    walked from there toward the held position ends at the tip, which takes the track."""
    case = generate_case(9943, frames=90, size=512)
    visible = list(case.visible)
    tracker = SiameseTracker(previous_network, num_threads=1, policy=SearchPolicy(**ALONE))
    errors, _ = _errors(tracker, case.frames, case.boxes, visible)
    assert tracker.other_end_moves >= 1
    assert (errors > 5).mean() < 0.1
    plain = SiameseTracker(previous_network, num_threads=1, policy=SearchPolicy(**ALONE, refind_coil_end=False))
    plain_errors, _ = _errors(plain, case.frames, case.boxes, visible)
    assert (plain_errors > 5).mean() > 0.4


def test_a_rival_scored_at_the_crops_centre_takes_back_a_track_held_by_a_look_alike():
    """140020 (a fresh run of stop 27, not a training seed), shipped weights: the tip turns too dark
    at frames 17-26 and the track settles on the edge of a contrast-filled vessel beside it, which
    scores 0.6-0.8 at the centre of the search crop. The tip, back in view from frame 27, lies 25-35 px
    away in the same crop and scores less there than the look-alike, but 0.85-0.9 in a crop centred on
    it. Off (the default), the track stays off the tip to the end of the run (29-70 px by frame 45).
    With ``rival_score`` the strongest other peak is searched again at the crop's centre, and at
    frame 37 it takes the track back, which then stays within 5 px to the end."""
    case = generate_case(140020, frames=90, size=512)
    visible = list(case.visible)
    scored = np.asarray([i for i in range(visible.index(True) + 1, len(visible)) if visible[i]])
    after = scored >= 37
    plain = SiameseTracker(num_threads=1, policy=SearchPolicy(**ALONE))
    plain_errors, _ = _errors(plain, case.frames, case.boxes, visible)
    assert plain.rivals_scored == 0
    assert (plain_errors[(scored >= 37) & (scored <= 45)] > 20).all()
    rival = SiameseTracker(num_threads=1, policy=SearchPolicy(**ALONE, rival_score=0.9))
    errors, _ = _errors(rival, case.frames, case.boxes, visible)
    assert rival.rival_moves >= 1
    assert (errors[after] < 5).all() and after.sum() >= 40
