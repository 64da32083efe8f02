"""``python -m benchmarks.heldout_xa.montage DATA --out DIR``: PNG contact sheets to look at.

Per run: a row of frames spread over the run, as tiptrack's own reader displays them, with the
true box (green where the target is marked visible, red where not, with the reason), and
below it the same frames cropped round the target and enlarged, so that one can check by eye
that every box marked visible has its target in it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from annotations.errors import TiptrackError
from annotations.sequence import open_sequence
from benchmarks.heldout_xa.summary import read_runs

_GREEN, _RED = (60, 200, 60), (40, 40, 230)


def contact_sheet(folder: Path, truth: dict, frames: int = 6, tile: int = 320, crop_px: int = 32) -> np.ndarray:
    with open_sequence(folder / "run.dcm") as sequence:
        picks = np.linspace(0, len(sequence) - 1, frames).round().astype(int)
        tops, crops = [], []
        for index in picks:
            image = sequence.frame(int(index))
            box = truth["boxes"][index]
            seen = truth["visible"][index]
            colour = _GREEN if seen else _RED
            scale = tile / image.shape[0]
            shown = cv2.cvtColor(cv2.resize(image, (tile, tile), interpolation=cv2.INTER_AREA), cv2.COLOR_GRAY2BGR)
            corner = (int(box[0] * scale) - 2, int(box[1] * scale) - 2)
            cv2.rectangle(shown, corner, (int(box[2] * scale) + 2, int(box[3] * scale) + 2), colour, 1)
            label = f"{index}" + ("" if seen else f" {truth['hidden_reasons'][index]}")
            cv2.putText(shown, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
            tops.append(shown)
            cx, cy = int((box[0] + box[2]) / 2), int((box[1] + box[3]) / 2)
            half = int(crop_px * image.shape[0] / 512)
            padded = np.pad(image, half, mode="constant")
            patch = padded[cy:cy + 2 * half, cx:cx + 2 * half]
            patch = cv2.cvtColor(cv2.resize(patch, (tile, tile), interpolation=cv2.INTER_NEAREST), cv2.COLOR_GRAY2BGR)
            zoom = tile / (2 * half)
            w = (box[2] - box[0]) * zoom / 2
            cv2.rectangle(patch, (int(tile / 2 - w), int(tile / 2 - w)), (int(tile / 2 + w), int(tile / 2 + w)), colour, 1)
            crops.append(patch)
    family = truth["family"]
    title = (f"{folder.name}  {truth['target']}  {family['mode']} contrast={family['contrast']}/{family['bolus']}  "
             f"{family['bits']}-bit {family['photometric']} {family['mapping']}  dose={family['dose']} "
             f"lag={family['lag']}  field={family['field']}  look-alikes={family['lookalikes']}  "
             f"{truth['motion_px_per_frame']['mean']:.1f} px/frame  {sum(truth['visible'])}/{len(truth['visible'])} visible")
    banner = np.full((22, tile * frames, 3), 255, np.uint8)
    cv2.putText(banner, title, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
    return np.vstack([banner, np.hstack(tops), np.hstack(crops)])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.heldout_xa.montage", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("data", metavar="DATA", help="a folder written by python -m benchmarks.heldout_xa")
    parser.add_argument("--out", required=True, metavar="DIR", help="folder for the PNG files")
    parser.add_argument("--frames", type=int, default=6, help="frames per run (default 6)")
    parser.add_argument("--runs", metavar="NAMES", help="comma-separated run names (default: all)")
    args = parser.parse_args(argv)
    data, out = Path(args.data), Path(args.out)
    try:
        runs = read_runs(data)
        if args.runs:
            wanted = set(args.runs.split(","))
            runs = [run for run in runs if run["name"] in wanted]
            if not runs:
                raise TiptrackError(f"no run named {args.runs}", data)
        out.mkdir(parents=True, exist_ok=True)
        for run in runs:
            path = out / f"{run['name']}.png"
            cv2.imwrite(str(path), contact_sheet(data / run["name"], run, args.frames))
            print(path)
    except TiptrackError as exc:
        print(f"heldout_xa: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
