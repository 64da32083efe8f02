"""Running ``python -m app`` as a real subprocess from the repository root, and checks
of the command-line contract (../shared/cli-contract.md) shared by the e2e CLI tests."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TIMEOUT_S = 240
ERROR_PREFIX = "tiptrack: error: "
STATUSES = ("confirmed", "disagreement", "single_a", "single_b", "unlabeled", "confirmed_absent")
SIAMESE_WEIGHTS = REPO / "tracker" / "weights" / "default.pt"


def tiptrack(*args, expect: int | None = 0, timeout: float = TIMEOUT_S) -> subprocess.CompletedProcess:
    """Run ``python -m app ARGS`` in the repository root; assert the exit code when ``expect`` is given."""
    env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONIOENCODING="utf-8")
    done = subprocess.run(
        [sys.executable, "-m", "app", *map(str, args)], cwd=REPO, env=env, capture_output=True, text=True,
        encoding="utf-8", timeout=timeout, check=False,
    )
    if expect is not None:
        assert done.returncode == expect, (
            f"tiptrack {' '.join(map(str, args))}: exit {done.returncode}, expected {expect}\n"
            f"stdout: {done.stdout[-2000:]}\nstderr: {done.stderr[-4000:]}"
        )
    return done


def read_json(path: Path):
    """A command's JSON: strict UTF-8 without a byte-order mark, parsed."""
    data = Path(path).read_bytes()
    assert not data.startswith(b"\xef\xbb\xbf"), f"{path} starts with a byte-order mark"
    return json.loads(data.decode("utf-8"))


def assert_one_error_line(done: subprocess.CompletedProcess, where: str | None = None, what: str | None = None) -> str:
    """Exit 2, and stderr is exactly one line ``tiptrack: error: WHAT (WHERE)``; returns the line."""
    assert done.returncode == 2, f"exit {done.returncode}, expected 2\nstderr: {done.stderr[-3000:]}"
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1, f"expected exactly one line on stderr, got {len(lines)}:\n{done.stderr[-3000:]}"
    line = lines[0]
    assert line.startswith(ERROR_PREFIX), line
    body = line[len(ERROR_PREFIX):]
    assert body.endswith(")") and " (" in body, f"not of the form 'WHAT (WHERE)': {line}"
    reason, place = _split_reason_where(body)
    assert reason.strip() and place.strip(), line
    if where is not None:
        assert where in place, f"WHERE is {place!r}, expected it to name {where!r}: {line}"
    if what is not None:
        assert what.lower() in reason.lower(), f"WHAT is {reason!r}, expected it to mention {what!r}: {line}"
    return line


def _split_reason_where(body: str) -> tuple[str, str]:
    """Split 'REASON (WHERE)' at the parenthesis that opens the final group (WHERE may hold parentheses)."""
    depth = 0
    for index in range(len(body) - 1, -1, -1):
        if body[index] == ")":
            depth += 1
        elif body[index] == "(":
            depth -= 1
            if depth == 0:
                return body[:index].rstrip(), body[index + 1:-1]
    raise AssertionError(f"unbalanced parentheses in {body!r}")


def assert_box(value, height: int | None = None, width: int | None = None, slack: float = 0.0) -> None:
    """A contract box: four finite floats [x1, y1, x2, y2] with x1 < x2 and y1 < y2 (inside the frame if given)."""
    assert isinstance(value, list) and len(value) == 4, value
    assert all(isinstance(v, float) and math.isfinite(v) for v in value), f"box values must be floats: {value}"
    x1, y1, x2, y2 = value
    assert x1 < x2 and y1 < y2, value
    if width is not None:
        assert -slack <= x1 and x2 <= width + slack, value
    if height is not None:
        assert -slack <= y1 and y2 <= height + slack, value


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def folder_snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative POSIX path -> bytes)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(Path(folder).rglob("*")) if p.is_file()}
