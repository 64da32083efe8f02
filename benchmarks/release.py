"""Turn training runs into the shipped weights: calibrate, evaluate, write the card data.

    python -m benchmarks.release --run runs/s5 --run runs/s2 [--members 2] [--out tracker/weights/default.pt]
    python -m benchmarks.release --average --run runs/ft-s10 --run runs/ft-s11 ...

Of several runs (the same recipe under different training seeds) the ``--members`` best
ship (1 by default: one network; more: their ensemble, which averages their outputs,
``tracker.models.ensemble``; seeds of one recipe lose the tip on different runs, and two
together lose it less often than either). With more runs than members, each run is
tracked alone on the selection runs (``SELECTION_SEEDS``) and the ones with the fewest
failures ship. With ``--average`` the runs are fine-tunes of one network (``tiptrack train
--init`` from the same weights) and ship as one network, the mean of their weights
(``tracker.models.weights.save_average``): one network's cost a frame.

Copies RUN/model.pt (fp16), joins the members' into one file or averages them, fits the confidence
calibration on held-out synthetic runs (seeds ``CALIBRATION_SEEDS``), measures the figures
on other held-out runs (``EVALUATION_SEEDS``; training uses seeds 10000 and up) and writes
``default.json`` next to the weights: config, the members' training commands, seeds,
training times and per-epoch validation, held-out figures and the file's sha256.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import torch

from annotations.atomic import write_json_atomic
from benchmarks.evaluate import evaluate, evaluate_in_processes, fit_platt, mirror_offset_of, seed_span, store_calibration
from tracker.models.weights import DEFAULT_WEIGHTS, save_average, save_ensemble
from tracker.training.trainer import machine  # where the card's figures were measured

if TYPE_CHECKING:
    from tracker.models.config import Config

# 400 fresh runs (33,286 scored frames, 3.5 % of them more than 2 px off): the Platt fit needs the frames
# that go wrong, and seeds 9000-9007 held six (a 5.28, b -5.92 on 693 frames). Fitted here, on 400 other
# fresh runs (163400-163799) the Brier score fell from 0.0213 to 0.0197 and the ECE from 0.016 to 0.010
CALIBRATION_SEEDS = list(range(163000, 163400))
# 48 runs: on 24-run sets one lost run moves the mean by 1-2 px. 9100-9111, 9200-9211, 9300-9323
# and 9400-9423 tuned the policy and the training, so they are not held out any more.
EVALUATION_SEEDS = list(range(9600, 9648))
SELECTION_SEEDS = list(range(9700, 9748))  # choosing among training seeds; used for nothing else
# With --mirror-offset, the mirrored pass's offset (tracker/models/mirror.py) is fitted on single crops of the
# first 100 of the calibration runs: about 1400 crops, a standard error of 0.01 px (4.5 min on one core).
# The shipped weights carry none: on 1000 fresh runs (169210-170209, declared beforehand) the correction
# made the answers more precise (median 0.433 -> 0.413 px, IoU 0.876 -> 0.882) and failed 1853 -> 1763
# frames, but 47 runs failed more frames and 41 fewer, and the declared rule asked for no more runs worse
# than better (tracker/weights/HISTORY.md, stop 36)
MIRROR_SEEDS = CALIBRATION_SEEDS[:100]
WORKERS = min(2, os.cpu_count() or 1)  # processes that track the calibration runs


def select_runs(runs: list[Path], count: int, seeds: list[int], frames: int,
                size: int = 512) -> tuple[list[Path], list[dict]]:
    """The ``count`` runs whose weights, each alone, lose the tip least on the selection runs
    (then: lowest mean error), best first; and every run's figures, in the order given."""
    from benchmarks.evaluate import evaluate_trackers
    from tracker.runtime import SiameseTracker

    trackers = [SiameseTracker(weights=str(run / "model.pt"), num_threads=1) for run in runs]
    candidates = [{"run": str(run), "failure_rate": round(figures["failure_rate"], 4),
                   "mean_center_error_px": round(figures["mean_center_error_px"], 3),
                   "lost_runs": figures["lost_runs"]}
                  for run, figures in zip(runs, evaluate_trackers(trackers, seeds, frames, size))]
    ranked = sorted(zip(runs, candidates), key=lambda pair: (pair[1]["failure_rate"], pair[1]["mean_center_error_px"]))
    return [run for run, _ in ranked[:count]], candidates


def training_command(run: Path, history: dict) -> str:
    """The ``tiptrack train`` line that reproduces ``run``: its flags, and a ``--config`` for every
    value of the run's config that differs from the recipe's defaults (a card that dropped one,
    e.g. the runs' length, would name a different network), and ``--init`` for a fine-tune."""
    from tracker.models.config import Config

    config = history["config"]
    train = config["train"]
    flagged = {"synthetic_cases", "epochs", "seed"}
    defaults = Config().to_dict()
    overrides = [f" --config {section}.{key}={value}"  # str(True) reads back as a bool too
                 for section in ("model", "train") for key, value in config.get(section, {}).items()
                 if not (section == "train" and key in flagged) and defaults[section].get(key) != value]
    start = history.get("initialised_from")  # a fine-tune: the weights it started from
    return (f"tiptrack train --out {run}" + (f" --init {start['weights']}" if start else "")
            + f" --synthetic {train['synthetic_cases']} --epochs {train['epochs']} --seed {train['seed']}"
            + "".join(overrides))


def release(runs: list[Path], out: Path, command: str, frames: int = 90,
            selection: list[dict] | None = None, average: bool = False, mirror_seeds: list[int] | None = None) -> dict:
    """Ship ``runs`` (one: its network; several: their ensemble, or with ``average`` the mean of
    their weights) to ``out`` with its card."""
    histories = [json.loads((run / "history.json").read_text()) for run in runs]
    # before ``out`` is written: a fine-tune's parent may be the file it replaces
    members = [_member(run, history) for run, history in zip(runs, histories)]
    out.parent.mkdir(parents=True, exist_ok=True)
    if average:
        save_average(out, [run / "model.pt" for run in runs])
    elif len(runs) == 1:
        shutil.copyfile(runs[0] / "model.pt", out)
    else:
        save_ensemble(out, [run / "model.pt" for run in runs])
    calibration, sha256, version, figures = _calibrate(out, frames, mirror_seeds=mirror_seeds)
    card = {
        "model_version": version,
        "sha256": sha256,
        "config": histories[0]["config"]["model"],
        "parameters": histories[0]["parameters"] if average else sum(h["parameters"] for h in histories),
        "release_command": command,
        "members_combined": "weights averaged: one network" if average else (
            "outputs averaged: an ensemble" if len(runs) > 1 else "one network"),
        "members": members,
        "selection": ({"seeds": SELECTION_SEEDS, "frames_per_case": frames, "candidates": selection}
                      if selection else None),
        "calibration": calibration,
        "held_out": figures,
        "released": _now(),
        **machine(),
    }
    write_json_atomic(out.with_suffix(".json"), card)
    return card


def recalibrate(out: Path, frames: int = 90, seeds: list[int] | None = None,
                evaluation_seeds: list[int] | None = None, mirror_seeds: list[int] | None = None) -> dict:
    """Fit the confidence of the shipped weights ``out`` again for the runtime tracker as it is now
    (its default search and backend: a change there changes the scores the fit maps), and measure
    the held-out figures again; the rest of the card beside ``out`` is kept, the recalibration added."""
    card_path = out.with_suffix(".json")
    card = json.loads(card_path.read_text())
    calibration, sha256, version, figures = _calibrate(out, frames, seeds, evaluation_seeds, mirror_seeds)
    command = f"python -m benchmarks.release --recalibrate {out}" + (" --mirror-offset" if mirror_seeds is not None else "")
    card.update({"model_version": version, "sha256": sha256, "calibration": calibration, "held_out": figures,
                 "recalibrated": {"command": command, "when": _now(), **machine()}})
    write_json_atomic(card_path, card)
    return card


def _calibrate(out: Path, frames: int, seeds: list[int] | None = None, evaluation_seeds: list[int] | None = None,
               mirror_seeds: list[int] | None = None) -> tuple[dict, str, str, dict]:
    """The Platt fit of ``out``'s default tracker on the calibration runs, stored in ``out``, after
    the mirror average's offset (``fit_mirror_offset``) when ``mirror_seeds`` are given (without
    them, an offset ``out`` already carries is kept); its sha256, model version and figures on the
    evaluation runs."""
    from tracker.runtime import SiameseTracker

    seeds = CALIBRATION_SEEDS if seeds is None else seeds
    kept = mirror_offset_of(torch.load(out, map_location="cpu", weights_only=True).get("calibration"))
    if mirror_seeds is not None:  # first: the tracker whose scores the Platt fit maps takes it
        mirror = fit_mirror_offset(out, mirror_seeds)
        kept = {"mirror_offset_px": mirror["offset_px"], "mirror_offset": {**mirror, "seeds": seed_span(mirror_seeds)}}
        store_calibration(out, kept)
    # one thread a process: steadier on shared cores; the 400 calibration runs take about 12 min on 2
    calibration_run = evaluate_in_processes([(out, None)], seeds, frames, workers=WORKERS)[0]
    calibration = fit_platt(calibration_run["_scores"], [e <= 2.0 for e in calibration_run["_errors"]])
    calibration["seeds"] = seed_span(seeds)
    calibration.update(kept)
    sha256 = store_calibration(out, calibration)
    tracker = SiameseTracker(weights=str(out), num_threads=1)
    figures = evaluate(tracker, EVALUATION_SEEDS if evaluation_seeds is None else evaluation_seeds, frames)
    return calibration, sha256, tracker.model_version, {k: v for k, v in figures.items() if not k.startswith("_")}


def fit_mirror_offset(weights: Path, seeds: list[int], frames: int = 90, every: int = 6,
                      jitter_px: float = 6.0) -> dict:
    """``mirror_offset`` of ``weights``' network on the crops ``mirror_offset_crops`` cuts from the
    synthetic runs ``seeds``."""
    from tracker.models.fuse import fuse_batchnorm
    from tracker.models.mirror import mirror_offset
    from tracker.models.weights import load_weights

    loaded = load_weights(weights)
    network = fuse_batchnorm(loaded.network.eval())
    return mirror_offset(network, mirror_offset_crops(loaded.config, seeds, frames, every, jitter_px))


def mirror_offset_crops(config: Config, seeds: list[int], frames: int = 90, every: int = 6,
                        jitter_px: float = 6.0) -> Iterator[tuple[torch.Tensor, torch.Tensor, tuple[float, float]]]:
    """(template, search crop, the tip in the crop) for ``mirror_offset``: per run, the template at the
    first visible frame's tip, and a search crop of every ``every``-th visible frame after it, centred
    within ``jitter_px`` of the tip (a generator seeded by the run's seed). Crops and tip are in the
    network's label convention (``config.train.network_point``), where the tracker cuts its own."""
    import numpy as np

    from annotations.synthetic import generate_case
    from tracker.models.siamese import normalise_crop
    from tracker.training.processing import crop_transform, warp_crop

    template_size, search_size = config.model.template_size, 96
    to_network = config.train.network_point
    tensor = lambda crop: normalise_crop(torch.from_numpy(crop)[None, None])  # noqa: E731
    for seed in seeds:
        case = generate_case(seed, frames=frames)
        visible = [i for i, v in enumerate(case.visible) if v]
        rng = np.random.default_rng(seed)
        start = to_network(*case.boxes[visible[0]].center)
        template = tensor(warp_crop(case.frames[visible[0]], crop_transform(start, template_size), template_size))
        for index in visible[1::every]:
            tip_x, tip_y = to_network(*case.boxes[index].center)
            centre = (round(tip_x + rng.uniform(-jitter_px, jitter_px)), round(tip_y + rng.uniform(-jitter_px, jitter_px)))
            matrix = crop_transform(centre, search_size)
            search = tensor(warp_crop(case.frames[index], matrix, search_size))
            yield template, search, (tip_x + matrix[0, 2], tip_y + matrix[1, 2])


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _member(run: Path, history: dict) -> dict:
    """One network's training, for the card."""
    train = history["config"]["train"]
    start = history.get("initialised_from")
    return {
        "training_command": training_command(run, history),
        "initialised_from": start and {**start, **_parent_training(Path(start["weights"]), start["sha256"])},
        "seed": train["seed"],
        "config": history["config"],
        "parameters": history["parameters"],
        "training_data": (f"{train['synthetic_cases']} synthetic runs of {train['synthetic_frames']} frames at "
                          f"{train['synthetic_size']} px (annotations.synthetic.generate_case, "
                          f"{_synthetic_seeds(history)}), split by sequence"),
        "train_sequences": history["train_sequences"],
        "validation_sequences": history["validation_sequences"],
        "epochs_done": history["epochs_done"],
        "training_seconds": round(sum(h["epoch_seconds"] for h in history["history"]), 1),
        "trained_on": history.get("trained_on"),  # the weights' bits hold on that kind of CPU (None: not recorded)
        "history": history["history"],
    }


def _parent_training(weights: Path, sha256: str) -> dict:
    """How the weights a fine-tune started from were made (the card then names every command
    that makes the network): from their run folder's history, or from their own release card
    (``default.json`` beside ``default.pt``) when it is the card of those very bytes."""
    path = weights.parent / "history.json"
    if path.is_file():
        history = json.loads(path.read_text())
        return {"training_command": training_command(weights.parent, history)}
    card_path = weights.with_suffix(".json")
    if not card_path.is_file():
        return {}
    card = json.loads(card_path.read_text())
    if card.get("sha256") != sha256:
        return {}
    return {"model_version": card.get("model_version"), "release_command": card.get("release_command"),
            "training_commands": [m.get("training_command") for m in card.get("members", [])]}


def _initialised_from(run: Path) -> str | None:
    """The sha256 of the weights a run was fine-tuned from (None: trained from scratch)."""
    start = json.loads((run / "history.json").read_text()).get("initialised_from")
    return start and start["sha256"]


def _synthetic_seeds(history: dict) -> str:
    """The generator's seeds of the training and validation runs, as "seeds FIRST-LAST"."""
    names = history["train_sequences"] + history["validation_sequences"]
    seeds = sorted(int(name.split("_", 1)[1]) for name in names if name.startswith("synthetic_"))
    return f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "no synthetic runs"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="calibrate and evaluate training runs and ship their weights")
    parser.add_argument("--run", type=Path, action="append",
                        help="training output folder (with model.pt, history.json); repeat for an ensemble")
    parser.add_argument("--recalibrate", type=Path, metavar="WEIGHTS",
                        help="instead of a release: fit the confidence of these shipped weights again (and their "
                             "held-out figures) for the runtime tracker as it is now; their card is kept and updated")
    parser.add_argument("--members", type=int, default=1, metavar="K",
                        help="ship the K runs that lose the tip least on the selection runs, as one ensemble "
                             "when K > 1 (default 1)")
    parser.add_argument("--average", action="store_true",
                        help="ship the mean of the runs' weights as one network; the runs must be fine-tunes "
                             "of the same weights (tiptrack train --init)")
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS, help="where the weights go")
    parser.add_argument("--frames", type=int, default=90, help="frames per held-out synthetic run")
    parser.add_argument("--mirror-offset", action="store_true",
                        help="before the confidence, fit the mirror average's offset (how far right the mirrored "
                             "pass answers; tracker/models/mirror.py) and store it for the tracker to take off; "
                             "the shipped weights carry none")
    args = parser.parse_args(argv)
    mirror_seeds = MIRROR_SEEDS if args.mirror_offset else None
    if args.recalibrate:
        if args.run:
            parser.error("--recalibrate takes no --run")
        if not args.recalibrate.is_file() or not args.recalibrate.with_suffix(".json").is_file():
            parser.error(f"no weights with a card beside them: {args.recalibrate}")
        return _report(recalibrate(args.recalibrate, args.frames, mirror_seeds=mirror_seeds))
    if not args.run:
        parser.error("give --run (a release) or --recalibrate")
    count = args.members
    if not 1 <= count <= len(args.run):
        parser.error(f"--members must be between 1 and the number of runs ({len(args.run)})")
    runs, selection = args.run, None
    for run in args.run:
        if not (run / "history.json").is_file() or not (run / "model.pt").is_file():
            parser.error(f"not a training run (no history.json or no model.pt): {run}")
    if args.average:
        if count != 1:
            parser.error("--average ships one network: it takes no --members")
        starts = {run: _initialised_from(run) for run in args.run}
        if None in starts.values() or len(set(starts.values())) != 1:
            named = ", ".join(f"{run} from {'sha256 ' + start[:12] if start else 'scratch'}"
                              for run, start in starts.items())
            parser.error(f"--average needs fine-tunes of the same weights ({named})")
    elif count < len(args.run):
        runs, selection = select_runs(args.run, count, SELECTION_SEEDS, args.frames)
        for candidate in selection:
            print(json.dumps(candidate))
        print("shipping " + ", ".join(str(run) for run in runs))
    command = "python -m benchmarks.release " + ("--average " if args.average else "") + " ".join(
        f"--run {run}" for run in args.run)
    if count != 1:
        command += f" --members {count}"
    if args.mirror_offset:
        command += " --mirror-offset"
    return _report(release(runs, args.out, command, args.frames, selection, average=args.average,
                           mirror_seeds=mirror_seeds))


def _report(card: dict) -> int:
    print(json.dumps({"sha256": card["sha256"], "held_out": card["held_out"], "calibration": card["calibration"]},
                     indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
