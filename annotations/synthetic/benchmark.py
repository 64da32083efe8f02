"""``python -m annotations.synthetic.benchmark``: generation time and tip motion, as a table.

Times ``generate_case`` (CPU seconds of this process) and compares the per-frame tip
displacement of synthetic runs with the real catheter-tip track of the Ambrosini TACE
run (``../shared/real-xa/ambrosini_tace_centerlines``, first point of each file, 1024 px,
halved to 512 px) when that folder is present beside the checkout.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from annotations.synthetic.generator import generate_case
from annotations.synthetic.scene import build_scene

REAL_TRACK = (Path(__file__).resolve().parents[2].parent / "shared" / "real-xa" / "ambrosini_tace_centerlines"
              / "data" / "dataset1" / "fluoro" / "centerlines")


def motion_row(name: str, track: np.ndarray) -> list[str]:
    velocity = np.diff(track, axis=0)
    step = np.hypot(*velocity.T)
    a, b = velocity[:-1] - velocity.mean(0), velocity[1:] - velocity.mean(0)
    smoothness = float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))
    return [name, f"{step.mean():.2f}", f"{np.median(step):.2f}", f"{np.percentile(step, 90):.2f}",
            f"{step.max():.2f}", f"{np.mean(step < 1):.0%}", f"{smoothness:.2f}"]


def print_table(header: list[str], rows: list[list[str]]) -> None:
    widths = [max(len(str(r[i])) for r in [header] + rows) for i in range(len(header))]
    for row in [header, ["-" * w for w in widths]] + rows:
        print("  ".join(str(v).rjust(w) for v, w in zip(row, widths)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cases", type=int, default=10, help="synthetic cases for the motion table")
    parser.add_argument("--timed", type=int, default=3, help="cases to time per size")
    args = parser.parse_args()

    rows = []
    for size in (256, 512):
        seconds = []
        for seed in range(args.timed):
            started = time.process_time()
            generate_case(seed, frames=90, size=size)
            seconds.append(time.process_time() - started)
        rows.append([f"{size}x{size}", "90", f"{np.mean(seconds):.2f}", f"{max(seconds):.2f}"])
    print("generate_case, CPU seconds (this process)")
    print_table(["size", "frames", "mean s", "max s"], rows)
    print()

    rows = []
    if REAL_TRACK.is_dir():
        files = sorted(REAL_TRACK.glob("*_catheterCenterline.txt"))
        real = np.array([np.loadtxt(f)[0] for f in files]) / 2.0
        rows.append(motion_row(f"real TACE tip ({len(files)} fr)", real))
    synthetic = []
    for seed in range(args.cases):
        track = build_scene(seed, 90, 512, frame_time_ms=66.7).tip_trajectory()
        synthetic.append(track)
        rows.append(motion_row(f"synthetic seed {seed}", track))
    steps = [np.hypot(*np.diff(t, axis=0).T) for t in synthetic]
    print("tip displacement per frame, px at 512x512 (synthetic at 15 fps); smooth = lag-1 velocity correlation")
    print_table(["track", "mean", "median", "p90", "max", "still", "smooth"], rows)
    print(f"synthetic overall: mean {np.mean([s.mean() for s in steps]):.2f} px/frame, "
          f"mean of per-case maxima {np.mean([s.max() for s in steps]):.2f} px")


if __name__ == "__main__":
    main()
