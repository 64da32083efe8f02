"""The training loop: SGD with momentum and a cosine schedule, checkpoints, exact resume,
validation by sequence, and DistributedDataParallel when started by torchrun.

Exact resume: pairs are a function of (seed, epoch, index), the DistributedSampler's
order of (seed, epoch), and a checkpoint (written at the end of every epoch) holds the
model, optimiser, schedule, epoch and history, so a resumed run continues with the same
parameters and the same batches as an uninterrupted one.

Under ``torchrun --nproc_per_node=N`` (WORLD_SIZE > 1) each process trains on its share
of every epoch's pairs (gloo on CPU, nccl on CUDA); only rank 0 writes files or shows
the progress bar.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from annotations.atomic import write_bytes_atomic, write_json_atomic
from tracker.models.config import Config
from tracker.models.siamese import build_model, parameter_count
from tracker.models.weights import FORMAT
from tracker.training.actor import TrackingActor, pair_metrics
from tracker.training.data import TrackingSequence, split_by_sequence
from tracker.training.sampler import PairDataset

CHECKPOINT_NAME = "checkpoint_last.pt"
WEIGHTS_NAME = "model.pt"


@dataclass
class Distributed:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @classmethod
    def from_environment(cls, device: str) -> "Distributed":
        world_size = int(os.environ.get("WORLD_SIZE", "1"))
        if world_size <= 1:
            return cls()
        if not dist.is_initialized():
            dist.init_process_group(backend="nccl" if device.startswith("cuda") else "gloo")
        return cls(dist.get_rank(), dist.get_world_size(), int(os.environ.get("LOCAL_RANK", "0")))


def cosine_factor(step: int, total: int, warmup: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    progress = min(1.0, (step - warmup) / max(1, total - warmup))
    return 0.5 * (1.0 + math.cos(math.pi * progress)) * 0.99 + 0.01


def state_dict_bytes(state: dict) -> bytes:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    return buffer.getvalue()


def save_weights(path: Path, network: torch.nn.Module, config: Config, extra: dict | None = None,
                 half: bool = True) -> str:
    """Weights-only file (fp16 storage by default); returns its sha256."""
    weights = {k: (v.half() if half and v.is_floating_point() else v) for k, v in network.state_dict().items()}
    data = state_dict_bytes({"format": FORMAT, "config": config.to_dict(), "state_dict": weights,
                             **(extra or {})})
    write_bytes_atomic(path, data)
    return hashlib.sha256(data).hexdigest()


class Trainer:
    def __init__(self, config: Config, out_dir: str | Path, sequences: list[TrackingSequence], device: str = "cpu",
                 progress: bool = True, log=print, data: list[str] | None = None) -> None:
        """``data``: the --data folders among ``sequences``, named in history.json."""
        self.config = config
        self.data = [str(folder) for folder in data or []]
        self.out_dir = Path(out_dir)
        self.distributed = Distributed.from_environment(device)
        if device.startswith("cuda") and self.distributed.world_size > 1:
            device = f"cuda:{self.distributed.local_rank}"
        self.device = torch.device(device)
        self.progress = progress and self.distributed.is_main
        self.log = log if self.distributed.is_main else (lambda *a, **k: None)
        train = config.train
        torch.set_num_threads(max(1, train.num_threads // self.distributed.world_size))
        torch.manual_seed(train.seed)
        train_sequences, validation_sequences = split_by_sequence(sequences, train.validation_fraction, train.seed)
        self.train_names = [s.name for s in train_sequences]
        self.validation_names = [s.name for s in validation_sequences]
        self.dataset = PairDataset(train_sequences, train, config.model, train.samples_per_epoch, train.seed)
        self.validation = (PairDataset(validation_sequences, train, config.model, train.validation_pairs,
                                       train.seed + 7919, augment=False) if validation_sequences else None)
        self.network = build_model(config.model).to(self.device)
        self.model = self.network
        if self.distributed.world_size > 1:
            self.model = torch.nn.parallel.DistributedDataParallel(
                self.network, device_ids=[self.device.index] if self.device.type == "cuda" else None)
        self.optimizer = torch.optim.SGD(self.network.parameters(), lr=train.lr, momentum=train.momentum,
                                         weight_decay=train.weight_decay)
        per_process = train.batch_size // self.distributed.world_size
        if per_process < 1:
            raise ValueError(f"batch size {train.batch_size} is smaller than the {self.distributed.world_size} processes")
        self.batch_per_process = per_process
        self.sampler = DistributedSampler(self.dataset, self.distributed.world_size, self.distributed.rank,
                                          shuffle=True, seed=train.seed, drop_last=True)
        self.steps_per_epoch = len(self.sampler) // per_process
        total = max(1, self.steps_per_epoch * train.epochs)
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(
            self.optimizer, lambda step: cosine_factor(step, total, train.warmup_steps))
        self.actor = TrackingActor(self.model, config)
        self.epoch = 0
        self.history: list[dict] = []
        self.initialised_from: dict | None = None  # the weights a fine-tune started from
        self.trained_on: list[dict] = [machine()]  # each machine that ran an epoch of this run (a resume adds one)
        self.started = time.time()

    # --- checkpoints ------------------------------------------------------------------
    def checkpoint_state(self) -> dict:
        return {"format": "tiptrack-checkpoint-1", "config": self.config.to_dict(), "epoch": self.epoch,
                "model": self.network.state_dict(), "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(), "history": self.history,
                "train_sequences": self.train_names, "validation_sequences": self.validation_names,
                "initialised_from": self.initialised_from, "trained_on": self.trained_on}

    def save_checkpoint(self) -> None:
        if not self.distributed.is_main:
            return
        self.out_dir.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(self.out_dir / CHECKPOINT_NAME, state_dict_bytes(self.checkpoint_state()))
        sha = save_weights(self.out_dir / WEIGHTS_NAME, self.network, self.config,
                           {"epoch": self.epoch, "history": self.history})
        write_json_atomic(self.out_dir / "history.json", {
            "config": self.config.to_dict(), "epochs_done": self.epoch, "history": self.history,
            "weights_sha256": sha, "parameters": parameter_count(self.network),
            "train_sequences": self.train_names, "validation_sequences": self.validation_names,
            "initialised_from": self.initialised_from, "trained_on": self.trained_on, "data": self.data})

    def initialise_from(self, path: str | Path) -> None:
        """Start from trained weights (a fine-tune): the optimiser and schedule start afresh."""
        data = Path(path).read_bytes()  # read once: loaded and hashed from the same bytes
        state = _load_checkpoint(io.BytesIO(data), self.device)
        weights = state.get("state_dict", state.get("model"))
        self.network.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in weights.items()})
        self.initialised_from = {"weights": str(path), "sha256": hashlib.sha256(data).hexdigest()}

    def resume(self, path: str | Path) -> None:
        state = _load_checkpoint(path, self.device)
        if state.get("format") != "tiptrack-checkpoint-1":
            raise ValueError(f"{path} is not a tiptrack training checkpoint")
        self.network.load_state_dict(state["model"])
        self.initialised_from = state.get("initialised_from")
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.epoch = int(state["epoch"])
        self.history = list(state["history"])
        here = machine()
        self.trained_on = list(state.get("trained_on") or [])
        if here not in self.trained_on:
            self.trained_on.append(here)

    # --- loop ---------------------------------------------------------------------------
    def train_epoch(self) -> dict[str, float]:
        self.model.train()
        self.dataset.set_epoch(self.epoch)
        self.sampler.set_epoch(self.epoch)
        loader = DataLoader(self.dataset, batch_size=self.batch_per_process, sampler=self.sampler,
                            drop_last=True, num_workers=0)
        totals: dict[str, float] = {}
        count = 0
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=self.steps_per_epoch, desc=f"epoch {self.epoch + 1}/{self.config.train.epochs}",
                       file=sys.stderr, mininterval=2.0, dynamic_ncols=True)
        for batch in loader:
            batch = {key: value.to(self.device) for key, value in batch.items()}
            loss, stats = self.actor(batch)
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if self.config.train.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(self.network.parameters(), self.config.train.grad_clip)
            self.optimizer.step()
            self.scheduler.step()
            for key, value in stats.items():
                totals[key] = totals.get(key, 0.0) + value
            count += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{stats['loss']:.3f}", lr=f"{self.scheduler.get_last_lr()[0]:.4f}")
        if bar is not None:
            bar.close()
        return {key: value / max(count, 1) for key, value in totals.items()}

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        if self.validation is None:
            return {}
        network = self.network
        network.eval()
        loader = DataLoader(self.validation, batch_size=64, shuffle=False, num_workers=0)
        errors: list[float] = []
        ious: list[float] = []
        for batch in loader:
            batch = {key: value.to(self.device) for key, value in batch.items()}
            outputs = network(batch["template"], batch["search"])
            metrics = pair_metrics(outputs, batch, self.config.model.fuse_stride)
            errors += metrics["center_error"]
            ious += metrics["iou"]
        errors_array = np.asarray(errors)
        return {"val_center_error_px": float(errors_array.mean()), "val_center_error_median_px": float(np.median(errors_array)),
                "val_iou": float(np.mean(ious)), "val_failure_rate": float((errors_array > 5.0).mean())}

    def fit(self, until_epoch: int | None = None) -> list[dict]:
        """Train to ``train.epochs`` (or stop after ``until_epoch``, as an interrupted run would)."""
        last = self.config.train.epochs if until_epoch is None else min(until_epoch, self.config.train.epochs)
        self.log(f"training {parameter_count(self.network)} parameters on {len(self.train_names)} sequences "
                 f"(validation: {len(self.validation_names)}), {self.steps_per_epoch} steps/epoch, "
                 f"{self.distributed.world_size} process(es), device {self.device}")
        while self.epoch < last:
            started = time.time()
            train_stats = self.train_epoch()
            if self.distributed.world_size > 1:
                train_stats = self._average(train_stats)
            validation = self.validate() if self.distributed.is_main else {}
            self.epoch += 1
            record = {"epoch": self.epoch, **{f"train_{k}": round(v, 5) for k, v in train_stats.items()},
                      **{k: round(v, 4) for k, v in validation.items()},
                      "lr": self.scheduler.get_last_lr()[0], "epoch_seconds": round(time.time() - started, 1)}
            self.history.append(record)
            self.log(json.dumps(record))
            self.save_checkpoint()
            if self.distributed.world_size > 1:
                dist.barrier()
        return self.history

    def _average(self, stats: dict[str, float]) -> dict[str, float]:
        keys = sorted(stats)
        values = torch.tensor([stats[k] for k in keys], dtype=torch.float64, device=self.device)
        dist.all_reduce(values)
        return {k: float(v) / self.distributed.world_size for k, v in zip(keys, values.tolist())}


def machine() -> dict:
    """The machine a network was trained or measured on, as far as its floating-point results go. The
    same command on the same data trains the same weights to the bit on one kind of CPU; on another
    (another model, other vector units) the numerical kernels round differently from the first epoch
    on, and the run ends in another network."""
    return {"machine": platform.machine(), "cpu": _cpu_model(),
            "cpu_capability": str(torch.backends.cpu.get_cpu_capability()), "torch": str(torch.__version__)}


def _cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo; ``platform.processor()`` elsewhere, often empty)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _load_checkpoint(path: str | Path | io.BytesIO, device) -> dict:
    """A checkpoint holds tensors and plain values only: refuse anything else (no pickle code runs)."""
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # torch raises several types, with multi-line messages, for a file that is not one
        raise ValueError(f"not a tiptrack checkpoint ({type(exc).__name__})") from None
    if not isinstance(state, dict):
        raise ValueError("not a tiptrack checkpoint (no dictionary inside)")
    return state
