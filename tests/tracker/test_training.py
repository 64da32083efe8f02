"""Training pipeline: crops, labels, GOT-10k reading, pair sampling, loss going down, exact resume."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from annotations.boxes import Box
from annotations.errors import BadInputError
from tests.tracker.tiny import tiny_config, toy_sequence
from tracker.models.config import Config
from tracker.runtime import CONFIDENCE_FEATURES
from tracker.training.augment import sample_geometry
from tracker.training.data import read_got10k, split_by_sequence
from tracker.training.losses import giou_loss
from tracker.training.processing import apply_transform, assign_labels, crop_transform, warp_crop
from tracker.training.sampler import PairDataset
from tracker.training.trainer import Trainer, cosine_factor


def test_label_assignment_gives_a_12px_tip_enough_positive_cells():
    labels = assign_labels((50.3, 61.7), (12.0, 12.0), grid=32, stride=4, positive_radius=2.0)
    positives = labels["cls"] > 0
    assert 9 <= positives.sum() <= 16
    rows, cols = np.nonzero(positives)
    centres_x = cols * 4 + labels["offset"][0][positives] * 4
    centres_y = rows * 4 + labels["offset"][1][positives] * 4
    np.testing.assert_allclose(centres_x, 50.3, atol=1e-4)
    np.testing.assert_allclose(centres_y, 61.7, atol=1e-4)
    assert labels["ctr"].max() <= 1 and labels["ctr"][positives].min() > 0.1
    np.testing.assert_allclose(np.exp(labels["size"][:, 0, 0]) * 16.0, 12.0, rtol=1e-5)
    empty = assign_labels(None, (0, 0), grid=8, stride=4, positive_radius=2.0)
    assert empty["cls"].sum() == 0


def test_crops_follow_the_box_coordinate_convention():
    frame = np.zeros((64, 64), np.uint8)
    frame[20, 30] = 255  # pixel (col 30, row 20): centre (30.5, 20.5)
    crop = warp_crop(frame, crop_transform((30.0, 20.0), 16), 16)  # pixel-aligned slice
    assert crop[8, 8] == 255 and crop.sum() == 255
    matrix = crop_transform((30.5, 20.5), 32, angle_deg=30.0, scale=1.1)
    rotated = warp_crop(frame, matrix, 32)
    u, v = apply_transform(matrix, 30.5, 20.5)
    assert (u, v) == pytest.approx((16.0, 16.0))
    row, col = np.unravel_index(int(np.argmax(rotated)), rotated.shape)
    assert abs(col + 0.5 - u) <= 1.0 and abs(row + 0.5 - v) <= 1.0
    edge = warp_crop(frame, crop_transform((2.0, 2.0), 16), 16)  # leaves the frame: replicated
    assert edge.shape == (16, 16)


def test_giou_loss_is_zero_for_equal_boxes_and_grows_apart():
    box = torch.tensor([[0.0, 0.0, 10.0, 10.0]])
    assert float(giou_loss(box, box)) == pytest.approx(0.0, abs=1e-6)
    assert float(giou_loss(box + 20, box)) > 1.0


def _write_got10k(root, sequence, absent=()):
    root.mkdir(parents=True)
    lines = []
    for index, (image, box) in enumerate(zip(sequence.frames, sequence.boxes)):
        cv2.imwrite(str(root / f"{index + 1:08d}.png"), image)
        x, y, w, h = box.as_xywh()
        lines.append("nan,nan,nan,nan" if index == 2 else f"{x:.3f}\t{y:.3f}\t{w:.3f}\t{h:.3f}")
    (root / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    (root / "absence.label").write_text("".join("1\n" if i in absent else "0\n" for i in range(len(lines))))
    (root / "meta_info.ini").write_text("[METAINFO]\nobject_class: guidewire tip\n")


def test_got10k_reader_is_tolerant_and_strict_where_it_matters(tmp_path):
    sequence = toy_sequence(0, frames=6, size=64)
    _write_got10k(tmp_path / "export" / "train" / "case_a", sequence, absent={4})
    (tmp_path / "export" / "list.txt").write_text("case_a\n")
    [read] = read_got10k(tmp_path / "export")
    assert read.name == "case_a" and read.frames.shape == (6, 64, 64)
    assert read.boxes[2] is None and read.boxes[4] is None  # nan line, absence flag
    assert read.boxes[0].center == pytest.approx(sequence.boxes[0].center, abs=1e-3)
    bad = tmp_path / "bad" / "seq"
    _write_got10k(bad, sequence)
    (bad / "groundtruth.txt").write_text("1,2,3\n")
    with pytest.raises(BadInputError, match="groundtruth.txt"):
        read_got10k(tmp_path / "bad")
    with pytest.raises(BadInputError):
        read_got10k(tmp_path / "nothing-here")


def test_split_by_sequence_keeps_sequences_whole():
    sequences = [toy_sequence(i, frames=3, size=32) for i in range(8)]
    train, validation = split_by_sequence(sequences, 0.25, seed=1)
    assert len(validation) == 2 and len(train) == 6
    assert not {s.name for s in train} & {s.name for s in validation}
    assert split_by_sequence(sequences, 0.25, seed=1)[1][0].name == validation[0].name


def test_pairs_are_a_function_of_seed_epoch_and_index():
    config = tiny_config()
    sequences = [toy_sequence(i, frames=8, size=96) for i in range(3)]
    dataset = PairDataset(sequences, config.train, config.model, 16, seed=5)
    first, again = dataset[3], dataset[3]
    for key in first:
        assert torch.equal(first[key], again[key])
    dataset.set_epoch(1)
    assert not torch.equal(dataset[3]["search"], first["search"])
    sample = first
    assert sample["template"].shape == (1, 32, 32) and sample["search"].shape == (1, 64, 64)
    assert sample["cls"].shape == (16, 16) and sample["offset"].shape == (2, 16, 16)
    labels = torch.stack([dataset[i]["has_target"] for i in range(16)])
    assert labels.min() >= 0 and labels.max() <= 1


@pytest.mark.parametrize("relative", [0.0, 8.0, 60.0])
def test_search_turns_against_the_template_up_to_the_relative_rotation(relative):
    config = Config().train
    config.relative_rotation_deg = relative
    rng = np.random.default_rng(3)
    turns = np.array([search.angle_deg - template.angle_deg
                      for template, search in (sample_geometry(rng, config) for _ in range(2000))])
    assert np.abs(turns).max() <= relative
    if relative:  # the turns fill the range, both ways
        assert np.abs(turns).max() > 0.9 * relative and (turns < 0).any() and (turns > 0).any()
    else:
        assert not turns.any()


def test_cosine_schedule_warms_up_then_decays():
    factors = [cosine_factor(step, 100, 10) for step in range(100)]
    assert factors[0] == pytest.approx(0.1) and factors[9] == pytest.approx(1.0)
    assert factors[10] > factors[50] > factors[99] > 0
    assert math.isclose(cosine_factor(100, 100, 10), 0.01)


def _toy_sequences():
    return [toy_sequence(seed, frames=10, size=96) for seed in range(5)]


def test_short_training_lowers_the_loss(tmp_path):
    config = tiny_config(**{"train.epochs": 6, "train.lr": 0.02})
    trainer = Trainer(config, tmp_path, _toy_sequences(), progress=False, log=lambda *a: None)
    history = trainer.fit()
    assert len(history) == 6
    assert history[-1]["train_loss"] < 0.8 * history[0]["train_loss"]
    assert "val_center_error_px" in history[-1] and "val_iou" in history[-1]
    assert (tmp_path / "model.pt").is_file() and (tmp_path / "history.json").is_file()


def test_resume_continues_exactly_as_an_uninterrupted_run(tmp_path):
    torch.set_num_threads(1)
    sequences = _toy_sequences()
    config = tiny_config(**{"train.epochs": 2})
    whole = Trainer(config, tmp_path / "whole", sequences, progress=False, log=lambda *a: None)
    whole.fit()
    interrupted = Trainer(tiny_config(**{"train.epochs": 2}), tmp_path / "part", sequences, progress=False,
                          log=lambda *a: None)
    interrupted.fit(until_epoch=1)
    resumed = Trainer(tiny_config(**{"train.epochs": 2}), tmp_path / "part", sequences, progress=False,
                      log=lambda *a: None)
    resumed.resume(tmp_path / "part" / "checkpoint_last.pt")
    assert resumed.epoch == 1
    resumed.fit()
    for key, value in whole.network.state_dict().items():
        assert torch.equal(value, resumed.network.state_dict()[key]), key
    assert [h["train_loss"] for h in whole.history] == [h["train_loss"] for h in resumed.history]


def test_a_fine_tune_records_the_weights_it_started_from_and_keeps_them_on_resume(tmp_path):
    import hashlib
    import json

    sequences = _toy_sequences()
    base = Trainer(tiny_config(**{"train.epochs": 1}), tmp_path / "base", sequences, progress=False,
                   log=lambda *a: None)
    base.fit()
    assert json.loads((tmp_path / "base" / "history.json").read_text())["initialised_from"] is None
    start = tmp_path / "base" / "model.pt"
    tuned = Trainer(tiny_config(**{"train.epochs": 2}), tmp_path / "tuned", sequences, progress=False,
                    log=lambda *a: None)
    tuned.initialise_from(start)
    for key, value in base.network.state_dict().items():  # the fine-tune starts from those weights
        if value.is_floating_point():
            assert torch.allclose(tuned.network.state_dict()[key], value, atol=1e-2, rtol=1e-2), key
    tuned.fit(until_epoch=1)
    expected = {"weights": str(start), "sha256": hashlib.sha256(start.read_bytes()).hexdigest()}
    assert json.loads((tmp_path / "tuned" / "history.json").read_text())["initialised_from"] == expected
    resumed = Trainer(tiny_config(**{"train.epochs": 2}), tmp_path / "tuned", sequences, progress=False,
                      log=lambda *a: None)
    resumed.resume(tmp_path / "tuned" / "checkpoint_last.pt")
    resumed.fit()
    assert json.loads((tmp_path / "tuned" / "history.json").read_text())["initialised_from"] == expected


def test_a_run_names_each_kind_of_machine_it_trained_on_and_the_card_carries_it(tmp_path):
    """Weights hold to the bit on the kind of CPU that trained them (the numerical kernels round differently
    on another), so the run's history says which it was, a resume elsewhere adds the second, and a release's
    card names it for each member."""
    import json

    from benchmarks.release import _member
    from tracker.training.trainer import machine

    here = machine()
    assert here["cpu_capability"] == torch.backends.cpu.get_cpu_capability() and here["torch"] == torch.__version__
    if Path("/proc/cpuinfo").is_file():
        assert here["cpu"]  # Linux names the model
    sequences = _toy_sequences()
    quiet = dict(progress=False, log=lambda *a: None)
    run = tmp_path / "run"
    Trainer(tiny_config(**{"train.epochs": 2}), run, sequences, **quiet).fit(until_epoch=1)
    assert json.loads((run / "history.json").read_text())["trained_on"] == [here]
    # the first epoch ran on another kind of machine: the checkpoint says so, and a resume here adds this one
    checkpoint = torch.load(run / "checkpoint_last.pt", map_location="cpu", weights_only=True)
    elsewhere = {**here, "cpu": "another CPU", "cpu_capability": "DEFAULT"}
    torch.save({**checkpoint, "trained_on": [elsewhere]}, run / "checkpoint_last.pt")
    resumed = Trainer(tiny_config(**{"train.epochs": 2}), run, sequences, **quiet)
    resumed.resume(run / "checkpoint_last.pt")
    resumed.fit()
    history = json.loads((run / "history.json").read_text())
    assert history["trained_on"] == [elsewhere, here]
    assert _member(run, history)["trained_on"] == [elsewhere, here]


def test_config_from_a_checkpoint_round_trips(tmp_path):
    config = tiny_config()
    assert Config.from_dict(config.to_dict()).model == config.model


def _two_tips_frame(apart: int = 40) -> tuple[np.ndarray, Box, tuple[float, float]]:
    """A dark blob with a wire (the tip) and its twin ``apart`` px to the right."""
    rng = np.random.default_rng(3)
    frame = np.clip(rng.normal(150, 4, (128, 160)), 0, 255).astype(np.uint8)
    for x, y in ((40, 60), (40 + apart, 60)):
        cv2.circle(frame, (x, y), 4, 40, -1)
        cv2.line(frame, (x, y), (x - 12, y + 20), 60, 2)
    return frame, Box.from_center(40, 60, 12, 12), (40.0 + apart, 60.0)


def test_look_alikes_are_the_twins_of_the_tip_and_never_the_tip():
    from tracker.training.sampler import look_alikes

    frame, box, twin = _two_tips_frame()
    peaks = look_alikes(frame, box, frame, box.center, count=3, min_distance=12.0)
    assert peaks and math.dist(peaks[0], twin) <= 2.0
    assert all(math.dist(p, box.center) >= 12.0 for p in peaks)
    assert all(math.dist(a, b) >= 12.0 for i, a in enumerate(peaks) for b in peaks[i + 1:])


@pytest.mark.parametrize("apart, tip_in_crop", [(20, True), (70, False)])
def test_distractor_pairs_centre_the_search_crop_on_a_look_alike(apart, tip_in_crop):
    from tracker.training.data import TrackingSequence
    from tracker.training.sampler import PairSampler, make_sample

    frame, box, twin = _two_tips_frame(apart)
    sequence = TrackingSequence("twins", np.stack([frame] * 4), (box,) * 4)
    config = tiny_config().merge({"train.distractor_fraction": 1.0, "train.negative_fraction": 0.0,
                                  "train.distractor_peaks": 1})
    pair = PairSampler([sequence], config.train).sample(np.random.default_rng(0))
    assert pair.search_center is not None and math.dist(pair.search_center, twin) <= 2.0
    sample = make_sample(pair, np.random.default_rng(1), config.train, config.model, augment=False)
    assert float(sample["has_target"]) == float(tip_in_crop)
    rows, cols = np.nonzero(sample["cls"].numpy())
    if tip_in_crop:  # the tip is labelled where it lies in the 64 px crop: left of its centre
        stride = config.model.fuse_stride
        assert cols.mean() * stride < 32 - 10 and abs(rows.mean() * stride - 32) <= 8
    else:
        assert rows.size == 0


def test_fine_tunes_of_one_network_release_as_the_mean_of_their_weights_and_others_are_refused(tmp_path):
    """``benchmarks.release --average`` averages fine-tunes of the same weights, with the settings and
    the confidence fitted under them in the file and the card; runs trained from scratch, fine-tuned
    from different weights, or not training runs are refused before anything is written."""
    import json

    from benchmarks.release import _member, main
    from tracker.models.weights import load_weights

    sequences = _toy_sequences()
    quiet = dict(progress=False, log=lambda *a: None)
    base = Trainer(tiny_config(**{"train.epochs": 1}), tmp_path / "base", sequences, **quiet)
    base.fit()
    tuned = []
    for seed in (1, 2):
        trainer = Trainer(tiny_config(**{"train.epochs": 1, "train.seed": seed}), tmp_path / f"ft{seed}", sequences,
                          **quiet)
        trainer.initialise_from(tmp_path / "base" / "model.pt")
        trainer.fit()
        tuned.append(tmp_path / f"ft{seed}")
    other = Trainer(tiny_config(**{"train.epochs": 1}), tmp_path / "other", sequences, **quiet)
    other.initialise_from(tuned[0] / "model.pt")  # a fine-tune of a fine-tune: a different start
    other.fit()
    out = tmp_path / "w.pt"
    for refused in ([tuned[0], tmp_path / "base"],  # one trained from scratch
                    [tuned[0], tmp_path / "other"],  # started from different weights
                    [tuned[0], tmp_path / "missing"]):  # not a training run
        with pytest.raises(SystemExit) as exit_:
            main(["--average", *[a for run in refused for a in ("--run", str(run))], "--out", str(out)])
        assert exit_.value.code == 2 and not out.exists()
    member = _member(tuned[0], json.loads((tuned[0] / "history.json").read_text()))
    assert f"--init {tmp_path / 'base' / 'model.pt'}" in member["training_command"]
    assert main(["--average", "--run", str(tuned[0]), "--run", str(tuned[1]), "--out", str(out),
                 "--setting", "window_influence=0.3", "--calibration-seeds", "880000:880002"]) == 0
    loaded = load_weights(out)
    assert loaded.settings.window_influence == 0.3 and loaded.calibration["method"] == "logistic"
    assert loaded.calibration["features"] == list(CONFIDENCE_FEATURES)
    card = json.loads(out.with_suffix(".json").read_text())
    assert card["sha256"] == loaded.sha256 and card["settings"]["window_influence"] == 0.3
    assert card["combined"] == "weights averaged: one network" and len(card["members"]) == 2


def test_the_train_help_gives_the_lines_that_made_the_shipped_network():
    import json

    from app.commands.train import DESCRIPTION

    card = json.loads((Path(__file__).resolve().parents[2] / "tracker" / "weights" / "default.json").read_text())
    assert card["members"][0]["training_command"] in DESCRIPTION
    assert card["release_command"] in DESCRIPTION.replace("\n", " ")


def test_the_confidence_fit_recovers_the_weights_that_made_the_outcomes():
    from benchmarks.release import fit_logistic

    rng = np.random.default_rng(3)
    features = {"score": rng.normal(0, 2, 20000), "likeness": rng.uniform(-1, 1, 20000)}
    z = 1.5 * features["score"] + 4.0 * features["likeness"] - 2.0
    correct = rng.uniform(size=z.size) < 1 / (1 + np.exp(-z))
    fit = fit_logistic(features, list(correct))
    assert fit["features"] == ["score", "likeness"]
    assert fit["weights"] == pytest.approx([1.5, 4.0], abs=0.15) and fit["bias"] == pytest.approx(-2.0, abs=0.15)
