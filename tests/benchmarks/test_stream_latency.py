"""The stream latency harness runs as documented: a real ``tiptrack stream`` process, a subscriber, a table."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_stream_latency_prints_one_row_per_source_rate():
    done = subprocess.run([sys.executable, "-m", "benchmarks.stream_latency", "--frames", "12", "--fps", "30"],
                          cwd=REPO, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert done.returncode == 0, done.stderr
    header, rule, *rows = [line for line in done.stdout.splitlines() if line.startswith("|")]
    columns = [cell.strip() for cell in header.strip("|").split("|")]
    assert columns[:4] == ["tracker", "source_fps", "received", "dropped"] and len(rows) == 1
    row = dict(zip(columns, (cell.strip() for cell in rows[0].strip("|").split("|"))))
    assert row["tracker"] == "siamese" and float(row["source_fps"]) == 30.0
    assert int(row["received"]) + int(row["dropped"]) <= 12 and int(row["received"]) >= 2
    assert float(row["latency_p50_ms"]) > 0
