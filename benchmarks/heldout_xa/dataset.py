"""Held-out runs on disk, in the layout ``tiptrack bench`` reads.

``OUT/run_NNN/run.dcm`` (multi-frame XA), ``OUT/run_NNN/ground_truth.json`` and an index
``OUT/dataset.json``. A run folder appears whole or not at all (written beside its place and
renamed). The same seed, size, frame count and pins give the same set, file for file.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from annotations.atomic import write_json_atomic
from annotations.errors import BadInputError
from benchmarks.heldout_xa.dicom_io import dataset
from benchmarks.heldout_xa.families import FAMILIES, Pins, balanced_assignments, check_families, draw_families
from benchmarks.heldout_xa.render import FirstFrameHidden, RenderedRun, render_run
from benchmarks.heldout_xa.scene import build_scene

GENERATOR = "heldout_xa"
VERSION = "1"
SIZES = (512, 1024)


def run_seeds(seed: int, runs: int) -> list[int]:
    state = np.random.SeedSequence([int(seed), 0x48E1]).generate_state(runs, dtype=np.uint32)
    return [int(value) for value in state]


ATTEMPTS = 20
FAMILY_DRAWS = 5  # families drawn again for a run when none of their scenes shows the target in frame 0


class NoVisibleScene(RuntimeError):
    """No scene of these families shows its target in frame 0."""


def scene_seed(seed: int, attempt: int) -> int:
    if attempt == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), attempt, 0x5CE]).generate_state(1, dtype=np.uint32)[0])


def generate_run(seed: int, families: dict[str, str], size: int = 512, frames: int = 90) -> RenderedRun:
    """One run; the same arguments always give the same run. Trackers are initialised on frame 0,
    so a scene whose target cannot be seen there is drawn again (same families, the next scene
    seed); ``run.scene.notes["attempt"]`` says how many were drawn before."""
    if size not in SIZES:
        raise ValueError(f"size must be one of {SIZES}, got {size}")
    if frames < 2:
        raise ValueError(f"a run needs at least 2 frames, got {frames}")
    families = check_families(families)
    reasons = []
    for attempt in range(ATTEMPTS):
        scene = build_scene(scene_seed(seed, attempt), size, frames, families)
        try:
            run = render_run(scene, require_first_visible=True)
        except FirstFrameHidden as hidden:
            reasons.append(hidden.reason)
            continue
        run.scene.notes["attempt"] = attempt
        run.scene.notes["seed"] = int(seed)
        return run
    raise NoVisibleScene(f"no scene of seed {seed} shows its target in frame 0 in {ATTEMPTS} draws "
                       f"({', '.join(sorted(set(reasons)))}) with families {families}")


def ground_truth(run: RenderedRun, name: str) -> dict:
    scene = run.scene
    steps = np.linalg.norm(np.diff(run.target_points, axis=0), axis=1)
    return {
        "name": name,
        "generator": GENERATOR,
        "generator_version": VERSION,
        "seed": scene.notes.get("seed", scene.seed),
        "scene_seed": scene.seed,
        "frames": scene.frames, "height": scene.size, "width": scene.size,
        "pixel_spacing_mm": round(scene.spacing_mm, 6),
        "frame_time_ms": round(scene.frame_time_ms, 4),
        "target": scene.target_kind,
        "family": {**scene.families, "size": str(scene.size)},
        "boxes": [box.as_list(3) for box in run.boxes],
        "visible": run.visible,
        "hidden_reasons": run.reasons,
        "target_points": [[round(float(u), 3), round(float(v), 3)] for u, v in run.target_points],
        "distractors": run.distractors,
        "motion_px_per_frame": {"mean": round(float(steps.mean()), 3), "max": round(float(steps.max()), 3)},
        "box_size_px": round(scene.box_px, 3),
        "acquisition": {
            "primary_angle_deg": round(scene.camera.primary_deg, 2),
            "secondary_angle_deg": round(scene.camera.secondary_deg, 2),
            "source_to_detector_mm": round(scene.camera.source_to_detector_mm, 1),
            "source_to_isocentre_mm": round(scene.camera.source_to_isocentre_mm, 1),
            "bits_stored": run.mapping.bits, "photometric": run.mapping.photometric,
            "window_center": round(run.mapping.window_center, 3), "window_width": round(run.mapping.window_width, 3),
            "voi_function": run.mapping.voi_function, "rescale_intercept": run.mapping.rescale_intercept,
            "median_counts": round(scene.detector.median_counts, 1), "lag": round(scene.detector.lag, 3),
            "gamma": round(scene.detector.gamma, 3), "field": scene.field_notes,
        },
        "notes": {**scene.notes, "chest": scene.chest.features},
    }


def write_run(run: RenderedRun, folder: Path, name: str) -> dict:
    """Write one run into ``folder`` (replacing it whole); returns its ground truth."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        ds = dataset(run, np.random.default_rng([run.scene.seed, 0xD1C0]))
        ds.save_as(work / "run.dcm", enforce_file_format=True)
        truth = ground_truth(run, name)
        write_json_atomic(work / "ground_truth.json", truth)
        if folder.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{folder.name}.old.", dir=folder.parent))
            os.replace(folder, old / "run")
            os.replace(work, folder)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(work, folder)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return truth


def generate_set(out: str | os.PathLike, runs: int, seed: int, size: int = 512, frames: int = 90,
                 pins: Pins | None = None, progress: Callable[[int, str, dict, float], None] | None = None) -> dict:
    """``runs`` runs in ``out/run_000`` ... and the index ``out/dataset.json``."""
    pins = pins or Pins({})
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BadInputError("exists and is not a folder", out)
    names = {f"run_{index:03d}" for index in range(runs)}
    stale = sorted(p.name for p in out.glob("run_*") if p.is_dir() and p.name not in names) if out.is_dir() else []
    if stale:  # tiptrack bench would read them as part of this set
        raise BadInputError(f"holds {', '.join(stale[:3])}{' ...' if len(stale) > 3 else ''} from another set: "
                            "give an empty folder", out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = run_seeds(seed, runs)
    presets = balanced_assignments(pins, runs, np.random.default_rng([int(seed), 0xBA1]))
    entries = []
    for index, (run_seed, preset) in enumerate(zip(seeds, presets)):
        started = time.perf_counter()
        for draw in range(FAMILY_DRAWS):
            key = [run_seed, 0xFA] if draw == 0 else [run_seed, 0xFA, draw]
            families = draw_families(np.random.default_rng(key), pins, preset)
            try:
                run = generate_run(run_seed, families, size, frames)
                break
            except NoVisibleScene:  # e.g. a faint microcatheter tip under dense contrast and strong noise
                if draw == FAMILY_DRAWS - 1:
                    raise
        name = f"run_{index:03d}"
        truth = write_run(run, out / name, name)
        seconds = time.perf_counter() - started
        entries.append({"name": name, "path": name, "seed": run_seed, "frames": frames, "size": size,
                        "target": truth["target"], "family": truth["family"],
                        "visible_frames": int(sum(truth["visible"])),
                        "pixel_spacing_mm": truth["pixel_spacing_mm"], "frame_time_ms": truth["frame_time_ms"],
                        "seconds": round(seconds, 2)})
        if progress is not None:
            progress(index, name, truth, seconds)
    index = {"generator": GENERATOR, "generator_version": VERSION, "seed": int(seed), "size": size,
             "frames": frames, "pins": pins.as_dict(), "families": {k: list(v) for k, v in FAMILIES.items()},
             "runs": entries}
    write_json_atomic(out / "dataset.json", index)
    return index
