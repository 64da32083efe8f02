"""``python -m annotations.synthetic.benchmark``: the generator's families, speed, motion and visibility, as tables.

- the families: each value's share over many drawn runs (families.py draws them alone, cheaply);
- generation time of ``generate_case`` (CPU seconds of this process) at 256 and 512 px;
- the target's displacement per frame (512 px), per target, motion family and frame rate, from the
  scene alone; beside it the real catheter-tip track of the Ambrosini TACE run
  (``../shared/real-xa/ambrosini_tace_centerlines``, first point of each file, 1024 px halved to
  512 px) when that folder is present beside the checkout;
- the share of frames where the target is visible, and why it is not, per target (as many runs
  of each) and per value of the families that decide it (rendered runs).
"""

from __future__ import annotations

import argparse
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from annotations.synthetic.families import FAMILIES, draw_families
from annotations.synthetic.generator import generate_case
from annotations.synthetic.scene import build_scene

REAL_TRACK = (Path(__file__).resolve().parents[2].parent / "shared" / "real-xa" / "ambrosini_tace_centerlines"
              / "data" / "dataset1" / "fluoro" / "centerlines")
VISIBILITY_FAMILIES = ("look", "contrast", "clutter", "detector", "window", "tone", "dose", "lag", "compression")


def motion_row(name: str, steps: list[np.ndarray]) -> list[str]:
    step = np.concatenate(steps)
    return [name, str(len(steps)), f"{step.mean():.2f}", f"{np.median(step):.2f}", f"{np.percentile(step, 90):.2f}",
            f"{np.percentile(step, 99):.2f}", f"{step.max():.2f}", f"{np.mean(step < 1):.0%}"]


def print_table(header: list[str], rows: list[list[str]], left: int = 1) -> None:
    """Columns after the first ``left`` are right-aligned (numbers); the first ones read as text."""
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    for row in [header, ["-" * w for w in widths]] + rows:
        print("  ".join(str(v).ljust(w) if i < left else str(v).rjust(w)
                        for i, (v, w) in enumerate(zip(row, widths))).rstrip())
    print()


def family_table(runs: int) -> None:
    drawn = [draw_families(seed) for seed in range(runs)]
    rows = []
    for name, family in FAMILIES.items():
        counts = Counter(d[name] for d in drawn)
        shares = ", ".join(f"{value} {counts[value] / runs:.0%}" for value in family.values)
        rows.append([name, shares, family.about])
    print(f"families: values and their shares over {runs} drawn runs")
    print_table(["family", "values (share)", "what"], rows, left=3)


def speed_table(timed: int) -> None:
    rows = []
    for size, frames in ((256, 60), (512, 60), (512, 90)):
        seconds = []
        for seed in range(timed):
            started = time.process_time()
            generate_case(seed, frames=frames, size=size)
            seconds.append(time.process_time() - started)
        rows.append([f"{size}x{size}", str(frames), f"{np.mean(seconds):.2f}", f"{max(seconds):.2f}"])
    print(f"generate_case, CPU seconds (this process), {timed} runs each")
    print_table(["size", "frames", "mean s", "max s"], rows)


def motion_tables(cases: int) -> None:
    header = ["runs", "n", "mean", "median", "p90", "p99", "max", "still"]
    rows = []
    if REAL_TRACK.is_dir():
        files = sorted(REAL_TRACK.glob("*_catheterCenterline.txt"))
        real = np.array([np.loadtxt(f)[0] for f in files]) / 2.0
        rows.append(motion_row(f"real TACE tip ({len(files)} fr)", [np.hypot(*np.diff(real, axis=0).T)]))
    by = defaultdict(list)
    for seed in range(cases):
        scene = build_scene(seed, 90, 512, families={"frame_rate": "15"})
        step = np.hypot(*np.diff(scene.target_trajectory(), axis=0).T)
        by["all"].append(step)
        for name in ("target", "motion", "pan"):
            by[f"{name}={scene.families[name]}"].append(step)
    rows += [motion_row(f"synthetic {key}", by[key]) for key in
             ["all"] + [f"{name}={value}" for name in ("target", "motion", "pan") for value in FAMILIES[name].values]
             if by[key]]
    print("target displacement per frame, px at 512x512, at 15 fps; still = share of steps under 1 px")
    print_table(header, rows)
    rows = []
    for rate in FAMILIES["frame_rate"].values:
        steps = [np.hypot(*np.diff(build_scene(seed, 60, 512, families={"frame_rate": rate}).target_trajectory(),
                                   axis=0).T) for seed in range(max(4, cases // 4))]
        rows.append(motion_row(f"{rate} fps", steps))
    print("target displacement per frame by frame rate, px at 512x512")
    print_table(header, rows)


def visibility_tables(cases: int, frames: int) -> None:
    seen = defaultdict(list)
    reasons = defaultdict(Counter)
    targets = FAMILIES["target"].values
    for index in range(cases):
        # As many runs of each target; the other families drawn, run by run.
        case = generate_case(index, frames=frames, size=512, families={"target": targets[index % len(targets)]})
        keys = ["all", f"target={case.target}"] + [f"{name}={case.families[name]}" for name in VISIBILITY_FAMILIES]
        for key in keys:
            seen[key] += case.visible
            reasons[key].update(r for r in case.hidden_reasons if r)
    rows = []
    order = ["all"] + [f"target={v}" for v in FAMILIES["target"].values] + \
        [f"{name}={value}" for name in VISIBILITY_FAMILIES for value in FAMILIES[name].values]
    for key in order:
        if not seen[key]:
            continue
        hidden = sum(reasons[key].values())
        why = ", ".join(f"{reason} {count / hidden:.0%}" for reason, count in reasons[key].most_common(4)) if hidden else ""
        rows.append([key, str(len(seen[key])), f"{np.mean(seen[key]):.0%}", why])
    print(f"target visible, share of frames ({cases} runs x {frames} frames at 512 px), and why not")
    print_table(["runs", "frames", "visible", "hidden because"], rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--drawn", type=int, default=5000, help="runs whose families are drawn for the share table")
    parser.add_argument("--timed", type=int, default=3, help="cases to time per size")
    parser.add_argument("--cases", type=int, default=60, help="scenes for the motion tables")
    parser.add_argument("--rendered", type=int, default=40, help="rendered runs for the visibility table")
    parser.add_argument("--frames", type=int, default=30, help="frames per rendered run")
    args = parser.parse_args()
    family_table(args.drawn)
    speed_table(args.timed)
    motion_tables(args.cases)
    visibility_tables(args.rendered, args.frames)


if __name__ == "__main__":
    main()
