"""``tiptrack train`` under torchrun with two processes on CPU (gloo), on tiny data."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import cv2

from tests.tracker.tiny import toy_sequence

REPO = Path(__file__).resolve().parents[2]

TINY = ["model.backbone_width=8", "model.neck_channels=16", "model.head_channels=16", "model.head_layers=1",
        "model.transformer_heads=2", "model.transformer_ffn=32", "model.dean_kernels=4", "model.search_size=64",
        "train.search_size=0", "train.samples_per_epoch=32", "train.batch_size=8", "train.validation_pairs=16",
        "train.warmup_steps=2", "train.search_shift_sigma=6", "train.search_shift_max=12",
        "train.validation_fraction=0.34"]


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _export(root: Path) -> None:
    for seed in range(3):
        sequence = toy_sequence(seed, frames=8, size=96)
        folder = root / f"seq_{seed}"
        folder.mkdir(parents=True)
        for index, image in enumerate(sequence.frames):
            cv2.imwrite(str(folder / f"{index + 1:08d}.png"), image)
        (folder / "groundtruth.txt").write_text(
            "".join(",".join(f"{v:.3f}" for v in box.as_xywh()) + "\n" for box in sequence.boxes))


def test_two_process_torchrun_trains_and_only_rank_zero_writes(tmp_path):
    _export(tmp_path / "data")
    out = tmp_path / "run"
    environment = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--nnodes=1",
               f"--master_port={_free_port()}", "-m", "app", "train", "--out", str(out), "--data",
               str(tmp_path / "data"), "--epochs", "2", "--seed", "3", "--no-progress"]
    for item in TINY:
        command += ["--config", item]
    result = subprocess.run(command, cwd=REPO, env=environment, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "2 process(es)" in result.stderr
    history = json.loads((out / "history.json").read_text())
    assert history["epochs_done"] == 2 and len(history["history"]) == 2
    assert "val_center_error_px" in history["history"][-1]
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint_last.pt", "history.json", "model.pt"]
    assert result.stdout.count("trained 2 epochs") == 1  # rank 0 only
