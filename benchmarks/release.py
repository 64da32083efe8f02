"""Turn training runs into shipped weights: settings, confidence and the card.

    python -m benchmarks.release --run runs/wide-s1 [--out tracker/weights/default.pt] [--setting KEY=VALUE ...]
    python -m benchmarks.release --average --run runs/ft-s1 --run runs/ft-s2 ...   # fine-tunes of one network
    python -m benchmarks.release --recalibrate tracker/weights/default.pt [--setting KEY=VALUE ...]

The weights file gets the runtime's settings (tracker/settings.py, with ``--setting`` changes) and
the confidence fitted under them: a logistic fit of P(centre error <= 5 px) on the runtime's
confidence features (tracker/runtime.py: the peak score, its strongest rival, the answer's likeness
to the init frame's target) on tracks of fresh runs of the training generator (``CALIBRATION_SEEDS``,
which training never uses).
The card (``default.json`` beside the weights) names the training commands, the data, the
settings, the calibration and the machine. The evidence a release is judged on comes from
``python -m benchmarks.generalisation``; ``--evidence FILE`` copies its JSON into the card.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import shutil
import time
from pathlib import Path

import numpy as np
import torch

from annotations.atomic import write_bytes_atomic, write_json_atomic
from benchmarks.generalisation import FAILURE_PX, run_jobs
from benchmarks.sets import parse_seeds, training_runs
from tracker.models.config import parse_overrides
from tracker.models.weights import DEFAULT_WEIGHTS, load_weights, save_average
from tracker.runtime import CONFIDENCE_FEATURES, confidence_features
from tracker.settings import TrackerSettings
from tracker.training.trainer import machine

CALIBRATION_SEEDS = "880000:880160"  # fresh runs of the training generator (training seeds are 10000-99999)
WORKERS = 2


def fit_logistic(features: dict[str, list[float]], correct: list[bool], iterations: int = 100) -> dict:
    """Logistic regression of ``correct`` on the named feature columns, by Newton's method."""
    names = list(features)
    x = np.column_stack([np.asarray(features[name], np.float64) for name in names] + [np.ones(len(correct))])
    y = np.asarray(correct, np.float64)
    w = np.zeros(x.shape[1])
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-(x @ w)))
        hessian = (x * (p * (1 - p) + 1e-9)[:, None]).T @ x + 1e-6 * np.eye(len(w))
        step = np.linalg.solve(hessian, x.T @ (p - y))
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    p = 1.0 / (1.0 + np.exp(-(x @ w)))
    return {"method": "logistic", "features": names, "weights": [float(v) for v in w[:-1]], "bias": float(w[-1]),
            "target": f"P(center error <= {FAILURE_PX:g} px)", "samples": int(y.size), "positive_rate": float(y.mean()),
            "brier": float(np.mean((p - y) ** 2))}


def _rewrite(path: Path, **entries) -> str:
    """Set top-level entries of the weights file ``path``; returns its new sha256."""
    state = torch.load(path, map_location="cpu", weights_only=True)
    state.update(entries)
    buffer = io.BytesIO()
    torch.save(state, buffer)
    write_bytes_atomic(path, buffer.getvalue())
    return hashlib.sha256(buffer.getvalue()).hexdigest()


def calibrate(weights: Path, settings: TrackerSettings, seeds: str = CALIBRATION_SEEDS, workers: int = WORKERS) -> dict:
    """Store ``settings`` in ``weights``, track the calibration runs under them and store the fit."""
    _rewrite(weights, settings=settings.to_dict(), calibration=None)
    runs = training_runs(parse_seeds(seeds))
    records = [result[-1] for result in run_jobs([("track", f"siamese={weights}", run, None) for run in runs], workers)]
    rows = [confidence_features(*values) for r in records for values in zip(r["score"], r["rival"], r["likeness"], r["case"])]
    features = {name: [row[name] for row in rows] for name in CONFIDENCE_FEATURES}
    correct = [e <= FAILURE_PX for r in records for e in r["error"]]
    calibration = {**fit_logistic(features, correct), "seeds": seeds}
    _rewrite(weights, settings=settings.to_dict(), calibration=calibration)
    return calibration


def training_command(run: Path, history: dict) -> str:
    """The ``tiptrack train`` line that reproduces ``run``: its flags and a ``--config`` for every value
    of its config that differs from the defaults, and ``--init`` for a fine-tune."""
    from tracker.models.config import Config

    config, defaults = history["config"], Config().to_dict()
    train = config["train"]
    flagged = {"synthetic_cases", "epochs", "seed"}
    overrides = [f" --config {section}.{key}={value}" for section in ("model", "train")
                 for key, value in config.get(section, {}).items()
                 if not (section == "train" and key in flagged) and defaults[section].get(key) != value]
    start = history.get("initialised_from")
    data = "".join(f" --data {folder}" for folder in history.get("data", []))
    return (f"tiptrack train --out {run}" + (f" --init {start['weights']}" if start else "") + data
            + f" --synthetic {train['synthetic_cases']} --epochs {train['epochs']} --seed {train['seed']}"
            + "".join(overrides))


def _member(run: Path, history: dict) -> dict:
    return {"training_command": training_command(run, history), "initialised_from": history.get("initialised_from"),
            "parameters": history["parameters"], "epochs_done": history["epochs_done"],
            "training_seconds": round(sum(h["epoch_seconds"] for h in history["history"]), 1),
            "trained_on": history.get("trained_on"), "last_epoch": history["history"][-1]}


def release(runs: list[Path], out: Path, settings: TrackerSettings, command: str, average: bool = False,
            evidence: dict | None = None, seeds: str = CALIBRATION_SEEDS) -> dict:
    histories = [json.loads((run / "history.json").read_text()) for run in runs]
    members = [_member(run, history) for run, history in zip(runs, histories)]  # before out is replaced
    out.parent.mkdir(parents=True, exist_ok=True)
    if average:
        save_average(out, [run / "model.pt" for run in runs])
    else:
        shutil.copyfile(runs[0] / "model.pt", out)
    calibration = calibrate(out, settings, seeds)
    loaded = load_weights(out)
    card = {"model_version": f"siamese-{loaded.config.model.name}-{loaded.sha256[:12]}", "sha256": loaded.sha256,
            "config": loaded.config.model.__dict__, "parameters": histories[0]["parameters"],
            "release_command": command, "members": members,
            "combined": "weights averaged: one network" if average else "one network",
            "settings": settings.to_dict(), "calibration": calibration, "evidence": evidence,
            "released": time.strftime("%Y-%m-%d", time.gmtime()), "released_on": machine()}
    write_json_atomic(out.with_suffix(".json"), card)
    return card


def recalibrate(weights: Path, settings: TrackerSettings, evidence: dict | None = None,
                seeds: str = CALIBRATION_SEEDS, command: str | None = None) -> dict:
    card_path = weights.with_suffix(".json")
    card = json.loads(card_path.read_text()) if card_path.is_file() else {}
    calibration = calibrate(weights, settings, seeds)
    loaded = load_weights(weights)
    card.update({"model_version": f"siamese-{loaded.config.model.name}-{loaded.sha256[:12]}",
                 "sha256": loaded.sha256, "settings": settings.to_dict(), "calibration": calibration,
                 "recalibrated": time.strftime("%Y-%m-%d", time.gmtime())})
    if command is not None:
        card["recalibrate_command"] = command
    if evidence is not None:
        card["evidence"] = evidence
    write_json_atomic(card_path, card)
    return card


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.release", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, action="append", default=[], help="training folder (model.pt, history.json)")
    parser.add_argument("--average", action="store_true", help="ship the mean of the runs' weights (fine-tunes of one network)")
    parser.add_argument("--recalibrate", type=Path, metavar="WEIGHTS", help="fit the settings and confidence of WEIGHTS again")
    parser.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS)
    parser.add_argument("--setting", action="append", default=[], metavar="KEY=VALUE", help="a tracker setting to ship")
    parser.add_argument("--evidence", type=Path, help="benchmarks.generalisation JSON to keep in the card")
    parser.add_argument("--calibration-seeds", default=CALIBRATION_SEEDS,
                        help=f"fresh runs of the training generator the confidence is fitted on (default {CALIBRATION_SEEDS})")
    args = parser.parse_args(argv)
    evidence = json.loads(args.evidence.read_text()) if args.evidence else None
    if args.recalibrate:
        base = load_weights(args.recalibrate).settings
        command = " ".join(["python -m benchmarks.release", f"--recalibrate {args.recalibrate}",
                            *(f"--setting {s}" for s in args.setting)])
        card = recalibrate(args.recalibrate, base.merged(parse_overrides(args.setting)), evidence,
                           args.calibration_seeds, command)
    else:
        if not args.run or (len(args.run) > 1 and not args.average):
            parser.error("give one --run, or several with --average")
        for run in args.run:
            if not (run / "history.json").is_file() or not (run / "model.pt").is_file():
                parser.error(f"not a training run (no history.json or no model.pt): {run}")
        if args.average:
            starts = {run: (json.loads((run / "history.json").read_text()).get("initialised_from") or {}).get("sha256")
                      for run in args.run}
            if None in starts.values() or len(set(starts.values())) != 1:
                named = ", ".join(f"{run} from {'sha256 ' + start[:12] if start else 'scratch'}"
                                  for run, start in starts.items())
                parser.error(f"--average needs fine-tunes of the same weights ({named})")
        settings = TrackerSettings().merged(parse_overrides(args.setting))
        command = " ".join(["python -m benchmarks.release", *(["--average"] if args.average else []),
                            *(f"--run {run}" for run in args.run), *(f"--setting {s}" for s in args.setting)])
        card = release(args.run, args.out, settings, command, args.average, evidence, args.calibration_seeds)
    print(json.dumps({k: card[k] for k in ("model_version", "calibration", "settings")}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
