"""Turn a training run into the shipped weights: calibrate, evaluate, write the card data.

    python -m tracker.release --run runs/default [--run runs/other ...] [--out tracker/weights/default.pt]

With several runs (the same recipe under different training seeds), each is tracked on
the selection runs (``SELECTION_SEEDS``) and the one with the fewest failures ships: a few
lost tracks decide the mean error, and seeds of one recipe differ in how many they lose.

Copies RUN/model.pt (fp16), fits the confidence calibration on held-out synthetic runs
(seeds ``CALIBRATION_SEEDS``), measures the figures on other held-out runs
(``EVALUATION_SEEDS``; training uses seeds 10000 and up) and writes ``default.json``
next to the weights: config, training command, seed, training time, per-epoch validation,
held-out figures and the file's sha256.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import time
from pathlib import Path

import torch

from annotations.atomic import write_json_atomic
from tracker.evaluate import evaluate, fit_platt, store_calibration
from tracker.models.weights import DEFAULT_WEIGHTS

CALIBRATION_SEEDS = list(range(9000, 9008))
# 48 runs: on 24-run sets one lost run moves the mean by 1-2 px. 9100-9111, 9200-9211, 9300-9323
# and 9400-9423 tuned the policy and the training, so they are not held out any more.
EVALUATION_SEEDS = list(range(9600, 9648))
SELECTION_SEEDS = list(range(9700, 9748))  # choosing among training seeds; used for nothing else
TRAINING_COMMAND = "tiptrack train --out runs/default --synthetic 32 --epochs 20 --seed 5"


def select_run(runs: list[Path], seeds: list[int], frames: int, size: int = 512) -> tuple[Path, list[dict]]:
    """The run whose weights lose the tip least on the selection runs (then: lowest mean error)."""
    from tracker.evaluate import evaluate_trackers
    from tracker.runtime import SiameseTracker

    trackers = [SiameseTracker(weights=str(run / "model.pt"), num_threads=1) for run in runs]
    candidates = [{"run": str(run), "failure_rate": round(figures["failure_rate"], 4),
                   "mean_center_error_px": round(figures["mean_center_error_px"], 3),
                   "lost_runs": figures["lost_runs"]}
                  for run, figures in zip(runs, evaluate_trackers(trackers, seeds, frames, size))]
    best, _ = min(zip(runs, candidates), key=lambda pair: (pair[1]["failure_rate"], pair[1]["mean_center_error_px"]))
    return best, candidates


def release(run: Path, out: Path, command: str, frames: int = 90, selection: list[dict] | None = None) -> dict:
    from tracker.runtime import SiameseTracker

    history = json.loads((run / "history.json").read_text())
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(run / "model.pt", out)
    tracker = SiameseTracker(weights=str(out), num_threads=1)  # one thread: steadier on shared cores
    calibration_run = evaluate(tracker, CALIBRATION_SEEDS, frames)
    calibration = fit_platt(calibration_run["_scores"], [e <= 2.0 for e in calibration_run["_errors"]])
    calibration["seeds"] = CALIBRATION_SEEDS
    sha256 = store_calibration(out, calibration)
    tracker = SiameseTracker(weights=str(out), num_threads=1)
    figures = evaluate(tracker, EVALUATION_SEEDS, frames)
    card = {
        "model_version": tracker.model_version,
        "sha256": sha256,
        "config": history["config"],
        "parameters": history["parameters"],
        "training_command": command,
        "seed": history["config"]["train"]["seed"],
        "training_data": (f"{history['config']['train']['synthetic_cases']} synthetic runs of "
                          f"{history['config']['train']['synthetic_frames']} frames at "
                          f"{history['config']['train']['synthetic_size']} px "
                          f"(annotations.synthetic.generate_case, {_synthetic_seeds(history)}), split by sequence"),
        "train_sequences": history["train_sequences"],
        "validation_sequences": history["validation_sequences"],
        "epochs_done": history["epochs_done"],
        "training_seconds": round(sum(h["epoch_seconds"] for h in history["history"]), 1),
        "history": history["history"],
        "selection": ({"seeds": SELECTION_SEEDS, "frames_per_case": frames, "candidates": selection}
                      if selection else None),
        "calibration": calibration,
        "held_out": {k: v for k, v in figures.items() if not k.startswith("_")},
        "released": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "torch": torch.__version__,
    }
    write_json_atomic(out.with_suffix(".json"), card)
    return card


def _synthetic_seeds(history: dict) -> str:
    """The generator's seeds of the training and validation runs, as "seeds FIRST-LAST"."""
    names = history["train_sequences"] + history["validation_sequences"]
    seeds = sorted(int(name.split("_", 1)[1]) for name in names if name.startswith("synthetic_"))
    return f"seeds {seeds[0]}-{seeds[-1]}" if seeds else "no synthetic runs"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="calibrate and evaluate a training run and ship its weights")
    parser.add_argument("--run", required=True, type=Path, action="append",
                        help="training output folder (with model.pt, history.json); repeat to ship the best of several")
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS, help="where the weights go")
    parser.add_argument("--command", default=TRAINING_COMMAND, help="the training command, for the card")
    parser.add_argument("--frames", type=int, default=90, help="frames per held-out synthetic run")
    args = parser.parse_args(argv)
    run, selection = args.run[0], None
    if len(args.run) > 1:
        run, selection = select_run(args.run, SELECTION_SEEDS, args.frames)
        for candidate in selection:
            print(json.dumps(candidate))
        print(f"shipping {run}")
    card = release(run, args.out, args.command, args.frames, selection)
    print(json.dumps({"sha256": card["sha256"], "held_out": card["held_out"], "calibration": card["calibration"]},
                     indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
