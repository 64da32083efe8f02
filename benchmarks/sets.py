"""The evaluation sets of the generalisation benchmark, each a list of ``EvalRun``.

- ``real``: the real runs of ``../shared/real-xa`` with the device end labelled by eye in the
  review UI (LabelMe files under ``tests/data/real_xa``; a file without a tip shape is a frame
  where the end cannot be seen). The images are read from the samples folder, never copied.
- ``heldout``: runs of ``benchmarks.heldout_xa``, a generator written apart from the training
  one (other rendering, devices, contrast, noise and display mapping), read from its output
  folder in the layout ``tiptrack synth`` writes.
- ``training``: fresh seeds of ``annotations.synthetic``, the generator the network trains on;
  reported beside the other two, never instead of them.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from annotations.boxes import Box
from annotations.errors import BadInputError

REPO_ROOT = Path(__file__).resolve().parents[1]
REAL_LABELS = REPO_ROOT / "tests" / "data" / "real_xa"
REAL_XA_DIR = Path(os.environ.get("TIPTRACK_REAL_XA", REPO_ROOT.parent / "shared" / "real-xa"))
SET_NAMES = ("real", "heldout", "training")


@dataclass
class EvalRun:
    set: str
    name: str
    frames: np.ndarray  # (N, H, W) uint8, display-mapped
    boxes: tuple[Box | None, ...]  # the labelled box where the target is visible
    visible: tuple[bool | None, ...]  # True / False (labelled "not visible") / None (not labelled)
    families: dict = field(default_factory=dict)  # what the generator drew, by family

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def first_visible(self) -> int | None:
        return next((i for i, seen in enumerate(self.visible) if seen), None)


# --- real runs labelled by eye ------------------------------------------------------------
def real_runs(labels: Path = REAL_LABELS, samples: Path = REAL_XA_DIR) -> list[EvalRun]:
    """Every labelled target of ``labels/targets.json`` whose source lies in ``samples``."""
    from annotations.labelme_io import read_annotator_folder
    from annotations.sequence import open_sequence

    index = labels / "targets.json"
    if not index.is_file():
        raise BadInputError("no index of the labelled real runs", index)
    if not samples.is_dir():
        raise BadInputError("the real X-ray samples are not here (they are not shipped with tiptrack)", samples)
    runs = []
    for target in json.loads(index.read_text(encoding="utf-8"))["targets"]:
        source = samples / target["source"]
        with open_sequence(source) as sequence:
            frames = np.stack([sequence.frame(i) for i in range(len(sequence))])
        folder = read_annotator_folder(labels / target["name"], frames=len(frames), height=frames.shape[1],
                                       width=frames.shape[2])
        if folder.problems:
            problem = folder.problems[0]
            raise BadInputError(problem.message, labels / target["name"] / Path(problem.file).name)
        boxes: list[Box | None] = [None] * len(frames)
        visible: list[bool | None] = [None] * len(frames)
        for frame, reading in folder.readings.items():
            visible[frame] = bool(reading.boxes)
            boxes[frame] = reading.boxes[0] if reading.boxes else None
        runs.append(EvalRun("real", target["name"], frames, tuple(boxes), tuple(visible),
                            {"target": target.get("device_end", "device end"), "source": target["source"]}))
    return runs


# --- the held-out generator ---------------------------------------------------------------
def heldout_runs(folder: Path, runs: int, seed: int, size: int = 512, frames: int = 90) -> list[EvalRun]:
    """The ``runs`` runs of ``benchmarks.heldout_xa`` from ``seed``, generated into ``folder``
    the first time (a later call reads them back)."""
    from tracker.bench_data import read_bench_sequence

    if not (folder / "dataset.json").is_file():
        command = [sys.executable, "-m", "benchmarks.heldout_xa", str(folder), "--runs", str(runs), "--seed",
                   str(seed), "--size", str(size), "--frames", str(frames)]
        subprocess.run(command, check=True, cwd=REPO_ROOT)
    index = json.loads((folder / "dataset.json").read_text(encoding="utf-8"))
    entries = index.get("runs", index.get("cases", []))
    result = []
    for entry in entries:
        run_folder = folder / entry.get("path", entry.get("name"))
        truth = json.loads((run_folder / "ground_truth.json").read_text(encoding="utf-8"))
        sequence = read_bench_sequence(run_folder, run_folder.name)
        visible = tuple(bool(v) for v in truth.get("visible", [True] * len(sequence)))
        families = dict(truth.get("family", {}))
        if "target" in truth:
            families.setdefault("target", truth["target"])
        result.append(EvalRun("heldout", run_folder.name, sequence.frames, sequence.boxes, visible, families))
    return result


# --- the training generator's fresh seeds -------------------------------------------------
def training_runs(seeds: list[int], frames: int = 90, size: int = 512) -> list[EvalRun]:
    from annotations.synthetic import generate_case

    runs = []
    for seed in seeds:
        case = generate_case(seed, frames=frames, size=size)
        boxes = tuple(box if seen else None for box, seen in zip(case.boxes, case.visible))
        families = dict(getattr(case, "families", None) or {"look": case.look})
        runs.append(EvalRun("training", f"synthetic_{seed}", np.asarray(case.frames, np.uint8), boxes,
                            tuple(bool(v) for v in case.visible), families))
    return runs


def parse_seeds(text: str) -> list[int]:
    """"A:B" (B excluded), "A,B,C", or both joined by commas."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if ":" in part:
            low, high = (int(v) for v in part.split(":"))
            seeds += list(range(low, high))
        elif part:
            seeds.append(int(part))
    return seeds
