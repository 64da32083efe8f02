"""Track held-out synthetic runs with the Siamese tracker: figures and confidence calibration.

    python -m benchmarks.evaluate [--weights W] [--seeds 9000:9012] [--frames 90] [--workers N]
                               [--fit-calibration]   # store Platt parameters in W
                               [--baseline W0]       # and W's gain over W0, paired by run
                               [--policy FIELD=VALUE]  # a SearchPolicy field, for every tracker

Each run is tracked from its first frame with a visible tip to its end without
re-initialisation; centre error, IoU and failures (centre error > 5 px) count the frames
where the tip is visible. A few lost runs decide the mean error and the failure rate, so both
come with a 95 % interval from resampling whole runs (the bootstrap over runs, not frames:
frames of one run are not independent). The calibration maps the raw peak score to P(centre error <= 2 px)
by logistic regression on its logit (Platt scaling), fitted on these runs: use seeds that
neither training nor the benchmark uses.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import json
import math
import time

import numpy as np
import torch

from annotations.atomic import write_bytes_atomic
from tracker.bench import FAILURE_PX, run_bootstrap


LOST_RUN_FAILURES = 0.05  # a run counts as lost when more than this share of its frames fail


# What a baseline may leave out: its flag, the flag's help, and the SearchPolicy fields that leave it
# out. Several may be given together; without --baseline, the baseline is --weights itself.
WITHOUT: dict[str, tuple[str, str, dict]] = {
    "coil walk": ("--baseline-without-coil-walk", "track the baseline without the walk along the coil",
                  dict(coil_walk=None)),
    "distractors": ("--baseline-without-distractors",
                    "track the baseline without following the look-alikes seen at init", dict(distractors=None)),
    "working scale": ("--baseline-without-working-scale",
                      "track the baseline at the frames' native resolution instead of shrinking frames larger "
                      "than 512 px", dict(working_size=None)),
    "motion context": ("--baseline-without-motion-context",
                       "track the baseline with the constant-velocity prediction alone as its motion prior, "
                       "without the surroundings' motion", dict(motion_context_size=None)),
    "carried position": ("--baseline-without-carried-position",
                         "the baseline holds a lost tip's position still, with a reach that grows by 15 px a "
                         "lost frame; with --baseline-without-motion-context, the search policy before both",
                         dict(context_size=None, jump_growth_px=15.0)),
    "mirror average": ("--baseline-without-mirror-average",
                       "track the baseline with the network alone, without averaging it with its mirror image",
                       dict(mirror_average=False)),
    "weak peak check": ("--baseline-without-weak-peak-check",
                        "the baseline takes a weak peak wherever it lies within reach, instead of following the "
                        "surroundings when a peak under weak_score lies away from where they moved",
                        dict(weak_score=None)),
}


def track_case(tracker, case) -> dict[str, list[float]]:
    visible = [i for i, v in enumerate(case.visible) if v]
    if not visible:
        return {"error": [], "iou": [], "score": [], "latency_ms": [], "confidence": []}
    start = visible[0]
    tracker.init(case.frames[start], case.boxes[start])
    result = {"error": [], "iou": [], "score": [], "latency_ms": [], "confidence": []}
    for index in range(start + 1, len(case.frames)):
        began = time.perf_counter()
        box, confidence = tracker.update(case.frames[index])
        result["latency_ms"].append((time.perf_counter() - began) * 1000)
        if case.visible[index]:
            result["error"].append(box.center_distance(case.boxes[index]))
            result["iou"].append(box.iou(case.boxes[index]))
            result["score"].append(tracker.last_score)
            result["confidence"].append(confidence)
    return result


def evaluate(tracker, seeds: list[int], frames: int, size: int = 512) -> dict:
    return evaluate_trackers([tracker], seeds, frames, size)[0]


def evaluate_trackers(trackers: list, seeds: list[int], frames: int, size: int = 512) -> list[dict]:
    """``evaluate`` of several trackers, each run generated once and tracked by all of them.
    One run is held at a time: 48 runs of 90 frames held together would take 1.1 GB."""
    return _figures(_track_runs(trackers, seeds, frames, size), seeds, len(trackers), frames)


def evaluate_in_processes(named: list[tuple], seeds: list[int], frames: int, size: int = 512,
                          workers: int = 1) -> list[dict]:
    """``evaluate_trackers`` of the trackers ``named``, each by a (weights, SearchPolicy or None)
    pair, with the runs shared among ``workers`` processes of one thread each: the same tracks,
    scores and errors as one process, run for run, in about 1/workers of the time; only the
    latencies differ. The release tracks its 400 calibration runs this way, and ``--workers`` the
    large checks."""
    if workers <= 1:
        return evaluate_trackers(_trackers(named), seeds, frames, size)
    tracked: dict[int, list[dict]] = {}
    for part in map_in_processes(_worker, [(named, seeds[k::workers], frames, size) for k in range(workers)]):
        tracked.update(part)
    return _figures(tracked, seeds, len(named), frames)


def map_in_processes(function, jobs: list) -> list:
    """``function`` of each job, in a fresh ("spawn") process a job; the results in the jobs' order.
    Each process loads its own tracker, so no network state or thread setting leaks between them."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(len(jobs), mp_context=get_context("spawn")) as pool:
        return list(pool.map(function, jobs))


def _trackers(named: list[tuple]) -> list:
    from tracker.runtime import SiameseTracker

    return [SiameseTracker(weights=None if weights is None else str(weights), policy=policy, num_threads=1)
            for weights, policy in named]


def _worker(job: tuple[list[tuple], list[int], int, int]) -> dict[int, list[dict]]:
    """One process of ``evaluate_in_processes``: its share of the runs."""
    named, seeds, frames, size = job
    return _track_runs(_trackers(named), seeds, frames, size)


def _track_runs(trackers: list, seeds: list[int], frames: int, size: int) -> dict[int, list[dict]]:
    """Each run generated from its seed and tracked by every tracker, from a fresh ``init``."""
    from annotations.synthetic import generate_case

    tracked = {}
    for seed in seeds:
        case = generate_case(seed, frames=frames, size=size)
        tracked[seed] = [track_case(tracker, case) for tracker in trackers]
    return tracked


def _figures(tracked: dict[int, list[dict]], seeds: list[int], count: int, frames: int) -> list[dict]:
    """The figures of each of ``count`` trackers, pooled over the runs in the seeds' order."""
    tallies = [_Tally() for _ in range(count)]
    for seed in seeds:
        for tally, result in zip(tallies, tracked[seed], strict=True):
            tally.add(seed, result)
    return [tally.figures(frames) for tally in tallies]


class _Tally:
    """One tracker's results, run by run, and the figures they pool to."""

    def __init__(self) -> None:
        self.seeds: list[int] = []
        self.pooled: dict[str, list[float]] = {"error": [], "iou": [], "score": [], "latency_ms": [], "confidence": []}
        self.per_case: list[dict] = []
        self.case_errors: list[np.ndarray] = []

    def add(self, seed: int, result: dict[str, list[float]]) -> None:
        self.seeds.append(seed)
        for key in self.pooled:
            self.pooled[key] += result[key]
        if result["error"]:
            errors = np.asarray(result["error"])
            self.case_errors.append(errors)
            self.per_case.append({"seed": seed, "mean_center_error_px": round(float(errors.mean()), 3),
                                  "failure_rate": round(float(np.mean(errors > FAILURE_PX)), 3)})

    def figures(self, frames: int) -> dict:
        error = np.asarray(self.pooled["error"])
        latency = np.asarray(self.pooled["latency_ms"])
        return {
            "seeds": self.seeds, "frames_per_case": frames, "frames_scored": int(error.size),
            "mean_center_error_px": float(error.mean()), "median_center_error_px": float(np.median(error)),
            "std_center_error_px": float(error.std()), "mean_iou": float(np.mean(self.pooled["iou"])),
            "failure_rate": float((error > FAILURE_PX).mean()), **run_bootstrap(self.case_errors),
            "lost_runs": sum(c["failure_rate"] > LOST_RUN_FAILURES for c in self.per_case),
            "latency_p50_ms": float(np.percentile(latency, 50)), "latency_p95_ms": float(np.percentile(latency, 95)),
            "fps": float(1000.0 / latency.mean()),
            "per_case": self.per_case, "_scores": self.pooled["score"], "_errors": self.pooled["error"],
        }


def paired_difference(baseline: list[dict], candidate: list[dict], resamples: int = 4000, seed: int = 0) -> dict:
    """The candidate's mean centre error and failure rate minus the baseline's, run by run on
    the same runs, with a 95 % bootstrap interval over runs. Pairing cancels what makes a run
    hard for both, so it resolves differences that the two separate intervals cannot."""
    before = {c["seed"]: c for c in baseline}
    after = {c["seed"]: c for c in candidate}
    seeds = [s for s in after if s in before]
    if not seeds:
        raise ValueError("the two evaluations share no run")
    picks = np.random.default_rng(seed).integers(0, len(seeds), (resamples, len(seeds)))
    figures = {"runs": len(seeds)}
    for key in ("mean_center_error_px", "failure_rate"):
        change = np.array([after[s][key] - before[s][key] for s in seeds])
        figures[key] = {"change": round(float(change.mean()), 4),
                        "ci95": [round(float(v), 4) for v in np.percentile(change[picks].mean(axis=1), [2.5, 97.5])],
                        "runs_better": int((change < 0).sum()), "runs_worse": int((change > 0).sum())}
    return figures


def fit_platt(scores: list[float], correct: list[bool], iterations: int = 100) -> dict:
    """Logistic regression of ``correct`` on logit(score), by Newton's method (2 parameters)."""
    s = np.clip(np.asarray(scores, np.float64), 1e-6, 1 - 1e-6)
    x = np.log(s / (1 - s))
    y = np.asarray(correct, np.float64)
    a, b = 1.0, 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-(a * x + b)))
        gradient = np.array([np.sum((p - y) * x), np.sum(p - y)])
        w = p * (1 - p) + 1e-9
        hessian = np.array([[np.sum(w * x * x), np.sum(w * x)], [np.sum(w * x), np.sum(w)]]) + 1e-6 * np.eye(2)
        step = np.linalg.solve(hessian, gradient)
        a, b = a - step[0], b - step[1]
        if np.abs(step).max() < 1e-8:
            break
    p = 1.0 / (1.0 + np.exp(-(a * x + b)))
    return {"method": "platt", "a": float(a), "b": float(b), "target": "P(center error <= 2 px)",
            "samples": int(y.size), "positive_rate": float(y.mean()),
            "brier": float(np.mean((p - y) ** 2)), "brier_raw": float(np.mean((s - y) ** 2))}


def mirror_offset_of(calibration: dict | None) -> dict:
    """The mirror average's offset a weights file's calibration carries (``benchmarks.release
    --mirror-offset``), to keep through a refit of the Platt fit: the scores fitted belong to the
    tracker that takes it off. Empty when there is none."""
    return {key: value for key, value in (calibration or {}).items() if key in ("mirror_offset_px", "mirror_offset")}


def store_calibration(path, calibration: dict) -> str:
    import hashlib
    state = torch.load(path, map_location="cpu", weights_only=True)
    state["calibration"] = calibration
    buffer = io.BytesIO()
    torch.save(state, buffer)
    write_bytes_atomic(path, buffer.getvalue())
    return hashlib.sha256(buffer.getvalue()).hexdigest()


def seed_span(seeds: list[int]) -> str:
    """``seeds`` as ``--seeds`` takes them: FIRST:LAST (exclusive) when they run without a gap, else a,b,c."""
    seeds = list(seeds)
    if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"{seeds[0]}:{seeds[-1] + 1}"
    return ",".join(str(seed) for seed in seeds)


def parse_seeds(text: str) -> list[int]:
    """``--seeds``: comma-separated seeds and FIRST:LAST spans (LAST exclusive), in the order given."""
    seeds = []
    for item in text.split(","):
        first, _, last = item.partition(":")
        seeds += range(int(first), int(last)) if last else [int(first)]
    return seeds


def search_policy(items: list[str]):
    """The default SearchPolicy with ``FIELD=VALUE`` items set. Only numbers and flags can be set, and
    ``none`` where the field may be None (a rule turned off)."""
    from tracker.models.config import convert_value, parse_overrides
    from tracker.runtime import SearchPolicy

    policy = SearchPolicy()
    fields = {f.name: str(f.type) for f in dataclasses.fields(SearchPolicy)}
    for name, value in parse_overrides(items).items():
        if name not in fields:
            raise KeyError(f"SearchPolicy has no field {name!r}")
        kinds = [part.strip() for part in fields[name].split("|")]
        kind = {"bool": bool, "int": int, "float": float}.get(kinds[0])
        if kind is None:
            raise ValueError(f"SearchPolicy.{name} is not a number or a flag")
        optional = "None" in kinds and value.lower() == "none"
        setattr(policy, name, None if optional else convert_value(value, kind, name))
    return policy


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", default=None, help="weights file (default: the shipped weights)")
    parser.add_argument("--seeds", default="9000:9012",
                        help="synthetic seeds: FIRST:LAST (LAST exclusive), a,b,c, or both (9000:9012,9600)")
    parser.add_argument("--frames", type=int, default=90, help="frames per synthetic run")
    parser.add_argument("--size", type=int, default=512, help="frame side of the synthetic runs, px (512 or 1024)")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes of one thread that share the runs (the same tracks; about 1/N of the time)")
    parser.add_argument("--fit-calibration", action="store_true", help="fit Platt scaling and store it in the weights file")
    parser.add_argument("--json", default=None, help="write the figures to this JSON file")
    parser.add_argument("--baseline", default=None,
                        help="weights to compare with on the same runs (paired by run; 'shipped' for the default); "
                             "with only --baseline-without-* flags, the baseline is --weights itself")
    parser.add_argument("--policy", action="append", default=[], metavar="FIELD=VALUE",
                        help="set a number or flag of SearchPolicy for every tracker of the run, e.g. "
                             "mirror_average=false (repeatable)")
    dests = {}  # part -> the attribute argparse gives its flag
    for part, (flag, text, fields) in WITHOUT.items():
        setting = ", ".join(f"{name}={value}" for name, value in fields.items())
        dests[part] = parser.add_argument(
            flag, action="store_true", help=f"{text} (SearchPolicy({setting})); may be given with the others").dest
    args = parser.parse_args(argv)
    from tracker.runtime import SiameseTracker

    try:
        policy = search_policy(args.policy)
    except (KeyError, ValueError) as exc:
        parser.error(f"--policy: {exc.args[0]}")
    tracker = SiameseTracker(weights=args.weights, policy=policy)
    named = [(tracker.weights_path, policy)]
    left_out = [part for part, dest in dests.items() if getattr(args, dest)]
    if args.baseline or left_out:
        weights = args.weights if not args.baseline else None if args.baseline == "shipped" else args.baseline
        baseline_policy = dataclasses.replace(policy)
        for part in left_out:
            for name, value in WITHOUT[part][2].items():
                setattr(baseline_policy, name, value)
        baseline = SiameseTracker(weights=weights, policy=baseline_policy)
        named.append((baseline.weights_path, baseline_policy))
    figures, *before = evaluate_in_processes(named, parse_seeds(args.seeds), args.frames, args.size, args.workers)
    if before:
        name = baseline.model_version + (" without the " + " and the ".join(left_out) if left_out else "")
        figures["against_baseline"] = {"baseline": name,
                                       **paired_difference(before[0]["per_case"], figures["per_case"])}
    figures["frame_size_px"] = args.size
    if args.fit_calibration:
        calibration = fit_platt(figures["_scores"], [e <= 2.0 for e in figures["_errors"]])
        calibration["seeds"] = seed_span(figures["seeds"])
        calibration.update(mirror_offset_of(tracker.calibration))
        figures["calibration"] = calibration
        figures["weights_sha256"] = store_calibration(tracker.weights_path, calibration)
    figures = {k: v for k, v in figures.items() if not k.startswith("_")}
    text = json.dumps(figures, indent=2)
    print(text)
    if args.json:
        from annotations.atomic import write_json_atomic
        write_json_atomic(args.json, figures)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
