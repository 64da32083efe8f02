"""``python -m benchmarks.heldout_xa.summary DATA [--bench BENCH_JSON]``: per-family tables.

Without ``--bench``: for every family and value, how many runs and frames, the share of frames
where the target is visible, and the target's mean motion. With ``--bench`` (the bench.json
that ``tiptrack bench DATA`` wrote): per tracker, the mean centre error and the failure rate
pooled over the scored frames of the runs with that value, so that a result can be read
family by family.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from annotations.errors import BadInputError, TiptrackError
from benchmarks.heldout_xa.families import FAMILIES


def read_runs(data: Path) -> list[dict]:
    runs = []
    for path in sorted(data.glob("*/ground_truth.json")):
        try:
            truth = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise BadInputError(f"unreadable ground truth: {exc}", path) from None
        if truth.get("generator") == "heldout_xa":
            runs.append(truth)
    if not runs:
        raise BadInputError("no held-out run (ground_truth.json from heldout_xa) found", data)
    return runs


def _per_sequence(bench: dict) -> dict[str, dict[str, dict]]:
    return {tracker: entry.get("per_sequence", {}) for tracker, entry in bench.get("trackers", {}).items()}


def family_table(runs: list[dict], bench: dict | None = None, families: list[str] | None = None) -> str:
    names = families or [*FAMILIES, "size"]
    trackers = _per_sequence(bench) if bench else {}
    header = ["family", "value", "runs", "frames", "visible", "px/frame"]
    for tracker in trackers:
        header += [f"{tracker} px", f"{tracker} >5px"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name in names:
        groups: dict[str, list[dict]] = defaultdict(list)
        for run in runs:
            groups[str(run["family"].get(name, "?"))].append(run)
        order = list(FAMILIES.get(name, ())) + sorted(set(groups) - set(FAMILIES.get(name, ())))
        for value in order:
            members = groups.get(value)
            if not members:
                continue
            frames = sum(len(run["visible"]) for run in members)
            visible = sum(sum(run["visible"]) for run in members)
            motion = sum(run["motion_px_per_frame"]["mean"] for run in members) / len(members)
            row = [name, value, str(len(members)), str(frames), f"{100 * visible / max(frames, 1):.0f}%", f"{motion:.1f}"]
            for per_sequence in trackers.values():
                scored = error_sum = failures = 0.0
                for run in members:
                    result = per_sequence.get(run["name"])
                    if not result or not result.get("frames_scored"):
                        continue
                    count = result["frames_scored"]
                    scored += count
                    error_sum += result["center_error_px"]["mean"] * count
                    failures += result["failure_rate"] * count
                row += [f"{error_sum / scored:.2f}", f"{100 * failures / scored:.1f}%"] if scored else ["n/a", "n/a"]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.heldout_xa.summary", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", metavar="DATA", help="a folder written by python -m benchmarks.heldout_xa")
    parser.add_argument("--bench", metavar="BENCH_JSON", help="bench.json of `tiptrack bench DATA` to split by family")
    parser.add_argument("--families", metavar="LIST", help="comma-separated families to show (default: all)")
    args = parser.parse_args(argv)
    try:
        runs = read_runs(Path(args.data))
        bench = None
        if args.bench:
            try:
                bench = json.loads(Path(args.bench).read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise BadInputError(f"unreadable bench report: {exc}", args.bench) from None
        families = [f.strip() for f in args.families.split(",")] if args.families else None
        unknown = [f for f in families or [] if f not in FAMILIES and f != "size"]
        if unknown:
            raise BadInputError(f"unknown family {', '.join(unknown)}", "--families")
        frames = sum(len(run["visible"]) for run in runs)
        print(f"{len(runs)} run(s), {frames} frames, {sum(sum(r['visible']) for r in runs)} with the target visible")
        print(family_table(runs, bench, families), end="")
    except TiptrackError as exc:
        print(f"heldout_xa: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
