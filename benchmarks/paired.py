"""Two trackers on the same runs: the difference in a rate, with a 95 % interval from resampling runs.

The generalisation benchmark's sets are a few dozen runs, and their figures hang on the few runs
that a tracker loses whole. A change is beyond noise where the interval of its difference from the
first tracker, resampling the runs with the same picks for both, leaves out zero.
"""

from __future__ import annotations

import numpy as np


def rate_metrics(failure_px: float, confident: float) -> dict:
    """Each rate as (numerator, denominator) counts of one run's records, pooled over runs as the
    benchmark's tables pool them."""
    def off(record):
        return [error > failure_px for error in record["error"]]

    return {
        "track": {
            "over_5px": lambda r: (sum(off(r)), len(r["error"])),
            "confident_wrong": lambda r: (sum(o and c >= confident for o, c in zip(off(r), r["confidence"])),
                                          len(r["error"])),
        },
        "propose": {
            "bad": lambda r: (sum(off(r)), len(r["error"])),
            "flagged": lambda r: (sum(r["flagged"]), len(r["error"])),
            "bad_unflagged": lambda r: (sum(o and not f for o, f in zip(off(r), r["flagged"])), len(r["error"])),
        },
    }


def paired_difference(first: dict[str, dict], other: dict[str, dict], metric, resamples: int = 2000,
                      seed: int = 0) -> dict | None:
    """``other`` minus ``first`` on a pooled rate, over the runs both were scored on, with a 95 % interval
    from resampling runs (the same picks for both): a set's figures hang on a few runs that fail whole,
    so a difference is beyond noise only where the interval leaves out zero. A fixed seed: the same
    records give the same interval."""
    names = sorted(name for name in first if name in other and metric(first[name])[1] > 0)
    if not names:
        return None
    a = np.array([metric(first[name]) for name in names], np.float64)
    b = np.array([metric(other[name]) for name in names], np.float64)
    difference = b[:, 0].sum() / b[:, 1].sum() - a[:, 0].sum() / a[:, 1].sum()
    picks = np.random.default_rng(seed).integers(0, len(names), (resamples, len(names)))
    resampled = b[picks, 0].sum(axis=1) / b[picks, 1].sum(axis=1) - a[picks, 0].sum(axis=1) / a[picks, 1].sum(axis=1)
    low, high = np.percentile(resampled, (2.5, 97.5))
    return {"runs": len(names), "difference": float(difference), "ci95": [float(low), float(high)],
            "beyond_noise": bool(low > 0 or high < 0)}


def paired_figures(track: dict, propose: dict, specs: list[str], sets: list[str], failure_px: float,
                   confident: float) -> dict:
    """Every tracker after the first against the first, per set and metric; ``track`` and ``propose``
    map (set, tracker) to {run name: records}."""
    metrics = rate_metrics(failure_px, confident)
    result = {}
    for set_name in sets:
        for spec in specs[1:]:
            row = {}
            for mode, records in (("track", track), ("propose", propose)):
                for key, metric in metrics[mode].items():
                    if (set_name, specs[0]) in records and (set_name, spec) in records:
                        row[f"{mode}_{key}"] = paired_difference(records[(set_name, specs[0])],
                                                                 records[(set_name, spec)], metric)
            result[(set_name, spec)] = row
    return result


def _points(figure: dict | None) -> str:
    if not figure:
        return "n/a"
    low, high = figure["ci95"]
    mark = " **beyond noise**" if figure["beyond_noise"] else ""
    return f"{100 * figure['difference']:+.1f} [{100 * low:+.1f}, {100 * high:+.1f}]{mark}"


def paired_table(paired: dict) -> str:
    lines = ["| set | tracker | runs | track > 5 px | confident & wrong | propose bad | flagged | bad and unflagged |",
             "|---|---|---|---|---|---|---|---|"]
    for (set_name, spec), row in paired.items():
        runs = next((f["runs"] for f in row.values() if f), 0)
        cells = [_points(row.get(key)) for key in ("track_over_5px", "track_confident_wrong", "propose_bad",
                                                   "propose_flagged", "propose_bad_unflagged")]
        lines.append(f"| {set_name} | {spec} | {runs} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
