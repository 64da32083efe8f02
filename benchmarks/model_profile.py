"""Per-frame cost of the network configurations on this machine's CPU: a table.

    python -m benchmarks.model_profile [--threads 2] [--frames 200] [--configs light,resnet18,resnet50]
                                     [--backends auto,onnxruntime,torch] [--config model.backbone_width=24]

For each configuration: parameters, template time (once per init), network time per
search crop (``track``, by PyTorch or onnxruntime: ``--backends``) and the whole tracker's ``update`` in the tracking state
(crop, network, decoding, window, sub-pixel peak; no re-detection) on a synthetic frame, as mean ms and frames per second, and p95.
Untrained weights are used for configurations other than the shipped one: cost does not
depend on the values. BatchNorm is folded as the runtime does.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from annotations.boxes import Box
from tracker.models.config import Config
from tracker.models.siamese import build_model, parameter_count
from tracker.models.weights import DEFAULT_WEIGHTS


def _time(function, repeats: int) -> np.ndarray:
    for _ in range(5):
        function()
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        times.append((time.perf_counter() - started) * 1000)
    return np.asarray(times)


def profile(backbone: str, threads: int, frames: int, device: str = "cpu", backend: str = "auto",
            overrides: tuple[str, ...] = ()) -> dict:
    """``overrides``: config values (``model.backbone_width=24``) of a network not shipped."""
    from tracker.models.config import parse_overrides
    from tracker.runtime import SiameseTracker
    from tracker.training.trainer import save_weights

    torch.set_num_threads(threads)
    config = Config()
    config.model.backbone = backbone
    config.model.name = backbone
    if overrides:
        config.merge(parse_overrides(list(overrides)))
    with tempfile.TemporaryDirectory() as folder:
        if backbone == "light" and not overrides and DEFAULT_WEIGHTS.is_file():
            weights = str(DEFAULT_WEIGHTS)
        else:
            weights = str(Path(folder) / "untrained.pt")
            save_weights(Path(weights), build_model(config.model), config, half=False)
        # Timed in the tracking state: untrained weights would otherwise count as lost and
        # time the re-detection scan (its cost is the 9 search crops of the tiled scan).
        tracker = SiameseTracker(weights=weights, device=device, num_threads=threads, backend=backend,
                                 settings={"lost_score": 0.0, "max_jump_px": 1e9, "redetect_after": 10**9})
    network = tracker._inference(tracker.settings.mirror_average)  # the network, or its graph in onnxruntime
    model = tracker.config.model
    z = torch.rand(1, 1, model.template_size, model.template_size, device=device) * 255
    size = tracker.settings.search_size
    x = torch.rand(1, 1, size, size, device=device) * 255
    with torch.inference_mode():
        template_ms = _time(lambda: network.template(z), max(10, frames // 10))
        features = network.template(z)
        track_ms = _time(lambda: network.track(features, x), frames)
    rng = np.random.default_rng(0)
    frame = rng.integers(60, 200, (512, 512), dtype=np.uint8)
    frame[250:262, 250:262] = 20
    tracker.init(frame, Box(250.0, 250.0, 262.0, 262.0))
    update_ms = _time(lambda: tracker.update(frame), frames)
    return {"config": backbone, "parameters": parameter_count(build_model(config.model)),
            "template_ms": float(template_ms.mean()), "track_ms": float(track_ms.mean()),
            "update_ms": float(update_ms.mean()), "update_p95_ms": float(np.percentile(update_ms, 95)),
            "fps": float(1000.0 / update_ms.mean()), "threads": threads, "backend": tracker.backend}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="per-frame cost of the Siamese tracker's configurations")
    parser.add_argument("--threads", type=int, default=2, help="threads per network call, torch or onnxruntime (default 2)")
    parser.add_argument("--frames", type=int, default=200, help="timed frames per configuration")
    parser.add_argument("--configs", default="light,resnet18,resnet50", help="backbones, comma-separated")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--config", action="append", default=[], metavar="KEY=VALUE",
                        help="a model config value for every configuration (repeatable), e.g. model.backbone_width=24")
    parser.add_argument("--backends", default="auto",
                        help="what runs the search crops: auto, onnxruntime, torch, comma-separated (default auto)")
    args = parser.parse_args(argv)
    rows = [profile(name, args.threads, args.frames, args.device, backend, tuple(args.config))
            for name in args.configs.split(",") for backend in args.backends.split(",")]
    print("| config | backend | parameters | template ms | network ms/frame | update ms/frame | update p95 ms | frames/s |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        print(f"| {row['config']} | {row['backend']} | {row['parameters']:,} | {row['template_ms']:.2f} | {row['track_ms']:.2f} | "
              f"{row['update_ms']:.2f} | {row['update_p95_ms']:.2f} | {row['fps']:.1f} |")
    from tracker.settings import TrackerSettings
    overrides = f", {' '.join(args.config)}" if args.config else ""
    print(f"({args.threads} threads, {args.device}, search crop {TrackerSettings().search_size} px{overrides})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
