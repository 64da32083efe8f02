"""``tiptrack train``: train the Siamese tip tracker from scratch."""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

NAME = "train"
HELP = "train the Siamese tip-tracking network (GOT-10k-style exports and/or synthetic runs)"
DESCRIPTION = """Train the Siamese tip-tracking network from scratch.

Data: one or more GOT-10k-style folders (--data, the tracking export) and/or N synthetic
runs generated on the fly (--synthetic N; seeds 10000 + 1000 * SEED + i, so held-out
evaluations can use other seeds). Validation sequences are split off by sequence.
Writes DIR/checkpoint_last.pt (for --resume), DIR/model.pt (weights for --weights) and
DIR/history.json (per-epoch loss, validation centre error and IoU) after every epoch.

Runs unchanged under torchrun --nproc_per_node=N (DistributedDataParallel: gloo on CPU,
nccl on CUDA); only rank 0 writes.

Example: the shipped network was trained by this line and released by
python -m benchmarks.release --run runs/w1 --setting redetect_crops=2 --setting case_weight=0.5
(tracker/weights/default.json keeps both):
  tiptrack train --out runs/w1 --synthetic 128 --epochs 20 --seed 1
"""

SYNTHETIC_SEED_BASE = 10000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for checkpoints, weights and history")
    parser.add_argument("--data", action="append", default=[], metavar="DIR",
                        help="GOT-10k-style folder (repeatable): sequences with groundtruth.txt and frames")
    parser.add_argument("--synthetic", type=int, default=None, metavar="N",
                        help="also train on N synthetic runs generated on the fly "
                             "(default: train.synthetic_cases when no --data is given, else 0)")
    parser.add_argument("--epochs", type=int, default=None, metavar="E", help="number of epochs (train.epochs)")
    parser.add_argument("--seed", type=int, default=None, metavar="S", help="seed of everything random (train.seed)")
    parser.add_argument("--resume", default=None, metavar="CKPT", help="continue from a checkpoint_last.pt")
    parser.add_argument("--init", default=None, metavar="WEIGHTS",
                        help="start from these weights (fine-tuning; optimiser and schedule start afresh)")
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config value, e.g. model.neck_channels=32 or train.lr=0.01 (repeatable); "
                             "unknown keys are an error")
    parser.add_argument("--device", default="cpu", choices=("cpu", "cuda"), help="where to train (default cpu)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar (logs only)")


def build_config(args: argparse.Namespace):
    from annotations.errors import BadInputError
    from tracker.models.config import Config, parse_overrides

    config = Config()
    try:
        config.merge(parse_overrides(args.config))
    except (KeyError, ValueError) as exc:
        raise BadInputError(str(exc.args[0] if exc.args else exc), "--config") from None
    if args.epochs is not None:
        config.train.epochs = args.epochs
    if args.seed is not None:
        config.train.seed = args.seed
    return config


def run(args: argparse.Namespace) -> int:
    from annotations.errors import BadInputError
    from tracker.training.data import read_got10k, synthetic_sequences
    from tracker.training.trainer import Trainer

    config = build_config(args)
    if Path(args.out).exists() and not Path(args.out).is_dir():  # found now, not after the first epoch
        raise BadInputError("exists and is not a folder", args.out)
    if args.resume and not Path(args.resume).is_file():
        raise BadInputError("checkpoint not found", args.resume)
    if args.device == "cuda":
        import torch
        if not torch.cuda.is_available():
            raise BadInputError("CUDA is not available on this machine", "--device")
    sequences = []
    for folder in args.data:
        sequences += read_got10k(folder)
    count = args.synthetic if args.synthetic is not None else (0 if args.data else config.train.synthetic_cases)
    config.train.synthetic_cases = count
    if count:
        started = time.time()
        sequences += synthetic_sequences(count, config.train.synthetic_frames, config.train.synthetic_size,
                                         SYNTHETIC_SEED_BASE + 1000 * config.train.seed)
        print(f"generated {count} synthetic runs in {time.time() - started:.1f} s", file=sys.stderr)
    if not sequences:
        raise BadInputError("nothing to train on: give --data DIR or --synthetic N", "command line")
    if args.init and not Path(args.init).is_file():
        raise BadInputError("weights not found", args.init)
    try:
        trainer = Trainer(config, args.out, sequences, device=args.device, progress=not args.no_progress,
                          log=lambda line: print(line, file=sys.stderr, flush=True), data=args.data)
    except ValueError as exc:  # e.g. no sequence with two labelled frames
        raise BadInputError(str(exc), ", ".join(args.data) or "--synthetic") from None
    if args.init:
        trainer.initialise_from(args.init)
    if args.resume:
        try:
            trainer.resume(args.resume)
        except (ValueError, KeyError, RuntimeError, AttributeError, EOFError, pickle.UnpicklingError) as exc:
            raise BadInputError(f"cannot resume: {exc}", args.resume) from None
    history = trainer.fit()
    if trainer.distributed.is_main and history:
        print(f"trained {trainer.epoch} epochs; last: {history[-1]}")
        print(f"weights: {Path(args.out) / 'model.pt'}")
    if trainer.distributed.world_size > 1:
        import torch.distributed as dist
        dist.destroy_process_group()
    return 0
