"""End-to-end latency of ``tiptrack stream``: capture to receipt over loopback.

    python -m benchmarks.stream_latency [--tracker siamese] [--frames 300] [--fps 15]

Writes a synthetic run, starts a real ``tiptrack stream`` process, subscribes from this
process and prints a table: latency from capture to receipt (p50, p95), sustained
frames per second, dropped frames, and how the time splits between decoding, tracking
and publishing (from the stream's own timing summary).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from app.stream.subscriber import TipSubscriber


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def run_once(sequence: Path, init: list[float], tracker: str, fps: float | None, frames: int) -> dict:
    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        stats_path = Path(tmp) / "stats.json"
        command = [
            sys.executable, "-m", "app", "stream", str(sequence),
            "--init", ",".join(f"{v:.3f}" for v in init),
            "--publish", f"tcp://127.0.0.1:{port}", "--control", "none",
            "--tracker", tracker, "--wait-subscriber", "60", "--stats-json", str(stats_path),
        ]
        if fps:
            command += ["--fps", str(fps)]
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                   env=dict(os.environ, PYTHONUNBUFFERED="1"))
        latencies, received_frames = [], []
        with TipSubscriber(f"tcp://127.0.0.1:{port}") as subscriber:
            first = last = None
            while True:
                got = subscriber.receive_raw(timeout_ms=60000 if first is None else 5000)
                if got is None:
                    break
                raw, t_receive = got
                message = json.loads(raw)
                latencies.append((t_receive - message["t_capture"]) * 1000.0)
                received_frames.append(message["frame"])
                first = first or t_receive
                last = t_receive
                if message["frame"] >= frames - 1:
                    break
        _, err = process.communicate(timeout=120)
        if process.returncode != 0:
            raise RuntimeError(err)
        summary = json.loads(stats_path.read_text())
    array = np.asarray(latencies[1:])  # frame 0 is the init frame
    return {
        "tracker": tracker,
        "source_fps": fps or "max",
        "received": len(received_frames),
        "dropped": summary["frames_dropped"],
        "sustained_fps": round((len(received_frames) - 1) / max(last - first, 1e-9), 1),
        "latency_p50_ms": round(float(np.percentile(array, 50)), 2),
        "latency_p95_ms": round(float(np.percentile(array, 95)), 2),
        "decode_p50_ms": summary["decode_ms"]["p50"],
        "track_p50_ms": summary["track_ms"]["p50"],
        "track_p95_ms": summary["track_ms"]["p95"],
        "publish_p50_ms": summary["publish_ms"]["p50"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tracker", default="siamese")
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--fps", type=float, action="append", help="source rate(s); default: 15, 30 and as fast as possible")
    parser.add_argument("--seed", type=int, default=4242)
    args = parser.parse_args(argv)
    from annotations.synthetic import generate_case, write_case

    case = generate_case(args.seed, frames=args.frames, size=512)
    with tempfile.TemporaryDirectory() as tmp:
        write_case(case, Path(tmp) / "case")
        sequence = Path(tmp) / "case" / "run.dcm"
        rows = [run_once(sequence, case.boxes[0].as_list(), args.tracker, fps, args.frames) for fps in (args.fps or [15.0, 30.0, None])]
    keys = list(rows[0])
    print("| " + " | ".join(keys) + " |")
    print("|" + "---|" * len(keys))
    for row in rows:
        print("| " + " | ".join(str(row[k]) for k in keys) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
