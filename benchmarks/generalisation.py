"""The tracking benchmark on evidence the network never trained on, printed as tables.

    python -m benchmarks.generalisation [--sets real,heldout,training] [--trackers siamese,csrt,ncc+kalman]
                                        [--heldout-runs 24 --heldout-seed 4200] [--training-seeds 990000:990024]
                                        [--propose-every 10] [--workers 2] [--json OUT]

A tracker is named as ``tiptrack track --tracker`` names it; ``siamese=FILE`` is the Siamese
tracker with other weights, ``siamese|KEY=VALUE|...`` with other settings (tracker/settings.py);
several may be compared in one run. Two modes, on every run:

- track: initialised on the first frame where the target is visible (its labelled box) and run to
  the end; scored on the frames where the target is visible: median and mean centre error, frames
  over 5 px, confident and wrong (over 5 px at confidence >= 0.8), and how well the confidence
  predicts "within 5 px" (Brier score, reliability table);
- propose: the labels of every K-th frame are trusted (as double-confirmed ones would be) and the
  frames between get ``tiptrack propose``'s proposals and flags (app/proposals.py's pieces):
  proposals more than 5 px off, flagged, and bad but unflagged.

Where several trackers run, each after the first is set against the first on the same runs: the
difference in each rate with a 95 % interval from resampling runs. A set's figures hang on the few
runs that fail whole, so a change is kept where its interval leaves out zero on the sets training
never saw, not where one figure moved.

The sets are described in benchmarks/sets.py. The training generator's figures are printed
beside the others, never instead of them.
"""

from __future__ import annotations

import argparse
import math
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from annotations.atomic import write_json_atomic
from benchmarks.paired import paired_figures, paired_table
from benchmarks.sets import REAL_LABELS, REAL_XA_DIR, SET_NAMES, EvalRun, heldout_runs, parse_seeds, real_runs, training_runs

FAILURE_PX = 5.0  # a frame more than this far from its label is off the target (a 12 px box's half width)
CONFIDENT = 0.8  # the review tool's bar: proposals under it are flagged low_confidence
RELIABILITY_BINS = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0001)
DEFAULT_TRACKERS = "siamese,csrt,ncc+kalman"
DEFAULT_CACHE = Path.home() / ".cache" / "tiptrack"

_tracker_cache: dict[str, object] = {}


def build(spec: str):
    """The tracker a spec names, one per process and spec: ``name``, ``siamese=WEIGHTS``, and for the
    Siamese tracker settings after a bar, ``siamese|memory_weight=0|window_influence=0.3``."""
    if spec not in _tracker_cache:
        from tracker.builder import build_tracker
        from tracker.models.config import parse_overrides
        from tracker.runtime import SiameseTracker

        base, *settings = spec.split("|")
        name, _, weights = base.partition("=")
        if settings:
            if name != "siamese":
                raise ValueError(f"only the siamese tracker takes settings: {spec!r}")
            _tracker_cache[spec] = SiameseTracker(weights or None, settings=parse_overrides(settings))
        else:
            _tracker_cache[spec] = build_tracker(name, weights=weights or None)
    return _tracker_cache[spec]


# --- one run ------------------------------------------------------------------------------
def track_run(spec: str, run: EvalRun) -> dict:
    tracker = build(spec)
    start = run.first_visible
    records = {"error": [], "confidence": [], "score": [], "rival": [], "likeness": [], "case": [], "latency_ms": []}
    if start is None:
        return records
    tracker.init(run.frames[start], run.boxes[start])
    for index in range(start + 1, len(run)):
        began = time.perf_counter()
        box, confidence = tracker.update(run.frames[index])
        records["latency_ms"].append((time.perf_counter() - began) * 1000.0)
        if run.visible[index]:
            records["error"].append(box.center_distance(run.boxes[index]))
            records["confidence"].append(float(np.clip(confidence, 0.0, 1.0)))
            records["score"].append(float(getattr(tracker, "last_score", confidence)))
            records["rival"].append(float(getattr(tracker, "last_rival", 0.0)))
            records["likeness"].append(float(getattr(tracker, "last_likeness", 0.0)))
            records["case"].append(float(getattr(tracker, "last_case", 0.0)))
    return records


def propose_run(spec: str, run: EvalRun, every: int) -> dict:
    """Trusted labels every ``every`` frames; proposals and flags between them."""
    from tracker.propagate import propagate

    tracker = build(spec)
    anchors = {frame: (run.boxes[frame] if run.visible[frame] else None)
               for frame in range(0, len(run), every) if run.visible[frame] is not None}
    records = {"error": [], "flagged": [], "hidden_flagged": []}
    if not any(box is not None for box in anchors.values()):
        return records
    began = time.perf_counter()
    result = propagate(list(run.frames), anchors, lambda: tracker)
    records["seconds"] = time.perf_counter() - began
    for proposal in result.proposals:
        if proposal.frame in anchors:
            continue
        if run.visible[proposal.frame]:
            records["error"].append(proposal.box.center_distance(run.boxes[proposal.frame]))
            records["flagged"].append(bool(proposal.flags))
        elif run.visible[proposal.frame] is False:
            records["hidden_flagged"].append(bool(proposal.flags))
    return records


def _job(job: tuple) -> tuple:
    mode, spec, run, every = job
    if mode == "track":
        return mode, spec, run.set, run.name, track_run(spec, run)
    return mode, spec, run.set, run.name, propose_run(spec, run, every)


# --- figures ------------------------------------------------------------------------------
def track_figures(records: list[dict]) -> dict:
    errors = np.array([e for r in records for e in r["error"]], np.float64)
    confidence = np.array([c for r in records for c in r["confidence"]], np.float64)
    latency = np.array([v for r in records for v in r["latency_ms"]], np.float64)
    if not len(errors):
        return {"frames": 0}
    on_target = (errors <= FAILURE_PX).astype(np.float64)
    reliability = []
    for low, high in zip(RELIABILITY_BINS[:-1], RELIABILITY_BINS[1:]):
        inside = (confidence >= low) & (confidence < high)
        if inside.any():
            reliability.append({"bin": [low, min(high, 1.0)], "frames": int(inside.sum()),
                                "mean_confidence": float(confidence[inside].mean()),
                                "on_target": float(on_target[inside].mean())})
    return {
        "runs": len(records), "frames": int(len(errors)),
        "median_px": float(np.median(errors)), "mean_px": float(errors.mean()), "max_px": float(errors.max()),
        "over_5px": float(np.mean(errors > FAILURE_PX)),
        "confident_wrong": float(np.mean((errors > FAILURE_PX) & (confidence >= CONFIDENT))),
        "brier": float(np.mean((confidence - on_target) ** 2)),
        "reliability": reliability,
        "fps": float(1000.0 / latency.mean()) if len(latency) else None,
        "p95_ms": float(np.percentile(latency, 95)) if len(latency) else None,
    }


def propose_figures(records: list[dict]) -> dict:
    errors = np.array([e for r in records for e in r["error"]], np.float64)
    flagged = np.array([f for r in records for f in r["flagged"]], bool)
    hidden = [f for r in records for f in r["hidden_flagged"]]
    if not len(errors):
        return {"proposals": 0}
    bad = errors > FAILURE_PX
    seconds = [r["seconds"] for r in records if "seconds" in r]
    return {
        "runs": len(records), "proposals": int(len(errors)),
        "bad": float(bad.mean()), "flagged": float(flagged.mean()), "bad_unflagged": float((bad & ~flagged).mean()),
        "bad_flagged_share": float(flagged[bad].mean()) if bad.any() else None,
        "hidden_proposals": len(hidden), "hidden_flagged": float(np.mean(hidden)) if hidden else None,
        "seconds_per_run": float(np.mean(seconds)) if seconds else None,
    }


def per_family(runs: list[EvalRun], records: dict[str, dict]) -> dict:
    """Track figures split by every family value the generator recorded."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for run in runs:
        for family, value in run.families.items():
            if isinstance(value, (str, int, float, bool)):
                groups[(family, str(value))].append(records[run.name])
    return {f"{family}={value}": track_figures(group) for (family, value), group in sorted(groups.items())}


def real_run_figures(records: dict[str, dict]) -> dict:
    """Per real run: how far the worst visible frame lies, and whether the frames off it are flagged."""
    result = {}
    for name, record in records.items():
        errors = np.asarray(record["error"])
        confidence = np.asarray(record["confidence"])
        if not len(errors):
            continue
        off = errors > FAILURE_PX
        result[name] = {"frames": int(len(errors)), "median_px": float(np.median(errors)), "max_px": float(errors.max()),
                        "within_4px": float(np.mean(errors <= 4.0)), "over_5px": int(off.sum()),
                        "off_and_unflagged": int((off & (confidence >= CONFIDENT)).sum())}
    return result


# --- tables -------------------------------------------------------------------------------
def _pct(value) -> str:
    return "n/a" if value is None else f"{100 * value:.1f} %"


def _num(value, digits: int = 2) -> str:
    return "n/a" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.{digits}f}"


def track_table(figures: dict) -> str:
    lines = ["| set | tracker | runs | frames | median px | mean px | > 5 px | confident & wrong | Brier | fps | p95 ms |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (set_name, spec), f in figures.items():
        if not f.get("frames"):
            continue
        lines.append(f"| {set_name} | {spec} | {f['runs']} | {f['frames']} | {_num(f['median_px'])} | {_num(f['mean_px'])} | "
                     f"{_pct(f['over_5px'])} | {_pct(f['confident_wrong'])} | {_num(f['brier'], 3)} | "
                     f"{_num(f['fps'], 0)} | {_num(f['p95_ms'], 1)} |")
    return "\n".join(lines)


def propose_table(figures: dict, every: int) -> str:
    lines = [f"| set | tracker | proposals (trusted every {every}) | > 5 px off | flagged | bad and unflagged | "
             "bad that are flagged | hidden-target proposals flagged | s a run |",
             "|---|---|---|---|---|---|---|---|---|"]
    for (set_name, spec), f in figures.items():
        if not f.get("proposals"):
            continue
        hidden = f"{_pct(f['hidden_flagged'])} of {f['hidden_proposals']}" if f["hidden_proposals"] else "none"
        lines.append(f"| {set_name} | {spec} | {f['proposals']} | {_pct(f['bad'])} | {_pct(f['flagged'])} | "
                     f"{_pct(f['bad_unflagged'])} | {_pct(f['bad_flagged_share'])} | {hidden} | "
                     f"{_num(f['seconds_per_run'], 1)} |")
    return "\n".join(lines)


def family_table(families: dict) -> str:
    lines = ["| family | frames | median px | > 5 px | confident & wrong |", "|---|---|---|---|---|"]
    for key, f in families.items():
        if f.get("frames"):
            lines.append(f"| {key} | {f['frames']} | {_num(f['median_px'])} | {_pct(f['over_5px'])} | "
                         f"{_pct(f['confident_wrong'])} |")
    return "\n".join(lines)


def reliability_table(figures: dict) -> str:
    lines = ["| set | tracker | confidence | frames | mean confidence | within 5 px |", "|---|---|---|---|---|---|"]
    for (set_name, spec), f in figures.items():
        for row in f.get("reliability", []):
            low, high = row["bin"]
            lines.append(f"| {set_name} | {spec} | {low:.1f}-{high:.1f} | {row['frames']} | "
                         f"{row['mean_confidence']:.3f} | {_pct(row['on_target'])} |")
    return "\n".join(lines)


def real_table(per_run: dict) -> str:
    lines = ["| real run | tracker | visible frames | median px | max px | within 4 px | over 5 px | off and unflagged |",
             "|---|---|---|---|---|---|---|---|"]
    for (name, spec), f in per_run.items():
        lines.append(f"| {name} | {spec} | {f['frames']} | {_num(f['median_px'])} | {_num(f['max_px'])} | "
                     f"{_pct(f['within_4px'])} | {f['over_5px']} | {f['off_and_unflagged']} |")
    return "\n".join(lines)


# --- the command --------------------------------------------------------------------------
def load_sets(args) -> list[EvalRun]:
    runs: list[EvalRun] = []
    for set_name in args.sets:
        if set_name == "real":
            runs += real_runs(Path(args.real_labels), Path(args.real_xa))
        elif set_name == "heldout":
            folder = Path(args.heldout_dir or DEFAULT_CACHE / f"heldout_xa-{args.heldout_seed}-{args.heldout_runs}")
            runs += heldout_runs(folder, args.heldout_runs, args.heldout_seed)
        elif set_name == "training":
            runs += training_runs(parse_seeds(args.training_seeds))
    return runs


def run_jobs(jobs: list[tuple], workers: int) -> list[tuple]:
    if workers <= 1:
        return [_job(job) for job in jobs]
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=_one_thread) as pool:
        return list(pool.map(_job, jobs, chunksize=1))


def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def benchmark(runs: list[EvalRun], specs: list[str], every: int | None, workers: int) -> dict:
    jobs = [("track", spec, run, None) for spec in specs for run in runs]
    if every:
        jobs += [("propose", spec, run, every) for spec in specs for run in runs]
    done = run_jobs(jobs, workers)
    track: dict[tuple, dict] = defaultdict(dict)
    propose: dict[tuple, dict] = defaultdict(dict)
    for mode, spec, set_name, name, records in done:
        (track if mode == "track" else propose)[(set_name, spec)][name] = records
    report = {"track": {}, "propose": {}, "families": {}, "real_runs": {}, "per_run": {}}
    sets = [s for s in SET_NAMES if any(run.set == s for run in runs)]
    for spec in specs:
        for set_name in sets:
            report["track"][(set_name, spec)] = track_figures(list(track[(set_name, spec)].values()))
            if every:
                report["propose"][(set_name, spec)] = propose_figures(list(propose[(set_name, spec)].values()))
            if set_name != "real":
                members = [run for run in runs if run.set == set_name]
                report["families"][(set_name, spec)] = per_family(members, track[(set_name, spec)])
        for name, figures in real_run_figures(track[("real", spec)]).items():
            report["real_runs"][(name, spec)] = figures
        for set_name in sets:
            for name, records in track[(set_name, spec)].items():
                figures = track_figures([records])
                report["per_run"][(set_name, spec, name)] = {k: figures.get(k) for k in ("frames", "median_px", "over_5px")}
    report["paired"] = paired_figures(track, propose, specs, sets, FAILURE_PX, CONFIDENT)
    return report


def print_report(report: dict, every: int | None) -> None:
    print("## Tracking from one init\n")
    print(track_table(report["track"]))
    if report["real_runs"]:
        print("\n## Real runs\n")
        print(real_table(report["real_runs"]))
    if every:
        print(f"\n## Propose, trusted labels every {every} frames\n")
        print(propose_table(report["propose"], every))
    if report.get("paired"):
        first = next(iter(report["track"]))[1]
        print(f"\n## Against {first}, paired over runs (percentage points, 95 % interval from resampling runs)\n")
        print(paired_table(report["paired"]))
    for (set_name, spec), families in report["families"].items():
        if families:
            print(f"\n## {set_name} runs by family, {spec}\n")
            print(family_table(families))
    print("\n## Reliability of the confidence (share of frames within 5 px, by confidence)\n")
    print(reliability_table(report["track"]))


def _json_ready(report: dict) -> dict:
    return {section: {" ".join(key) if isinstance(key, tuple) else key: value for key, value in entries.items()}
            for section, entries in report.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.generalisation", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--sets", default="real,heldout,training", help="comma-separated: " + ", ".join(SET_NAMES))
    parser.add_argument("--trackers", default=DEFAULT_TRACKERS, help=f"comma-separated (default {DEFAULT_TRACKERS})")
    parser.add_argument("--real-labels", default=str(REAL_LABELS), help="folder of the real runs' labels")
    parser.add_argument("--real-xa", default=str(REAL_XA_DIR), help="folder of the real X-ray samples")
    parser.add_argument("--heldout-dir", default=None, help="held-out runs (generated there when absent)")
    parser.add_argument("--heldout-runs", type=int, default=24)
    parser.add_argument("--heldout-seed", type=int, default=4200)
    parser.add_argument("--training-seeds", default="990000:990024", help="fresh seeds of the training generator")
    parser.add_argument("--propose-every", type=int, default=10, help="trusted labels every K frames (0: no propose)")
    parser.add_argument("--workers", type=int, default=1, help="processes of one thread each")
    parser.add_argument("--json", default=None, metavar="OUT", help="write every figure as JSON")
    args = parser.parse_args(argv)
    args.sets = [s.strip() for s in args.sets.split(",") if s.strip()]
    unknown = [s for s in args.sets if s not in SET_NAMES]
    if unknown:
        parser.error(f"unknown set(s) {', '.join(unknown)}; choose among {', '.join(SET_NAMES)}")
    specs = [s.strip() for s in args.trackers.split(",") if s.strip()]
    runs = load_sets(args)
    report = benchmark(runs, specs, args.propose_every or None, args.workers)
    print_report(report, args.propose_every or None)
    if args.json:
        write_json_atomic(args.json, _json_ready(report))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
