"""The README's quickstart and reviewer commands, run as a user would paste them, on synthetic runs.

Each line of the README's ``bash`` blocks in those sections runs in bash, in a fresh folder, with
the installed ``tiptrack`` first on the PATH. ``tiptrack serve`` runs until the review UI answers,
on a free port instead of the README's 8080, and is then stopped with Ctrl-C's signal.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"


def bash_lines(section: str) -> list[str]:
    """The command lines of the ``bash`` blocks under the README's ``## {section}`` heading."""
    text = README.read_text(encoding="utf-8")
    match = re.search(rf"^## {re.escape(section)}\n(.*?)(?=^## |\Z)", text, re.MULTILINE | re.DOTALL)
    assert match, f"README.md has no section {section!r}"
    blocks = re.findall(r"^```bash\n(.*?)^```", match.group(1), re.MULTILINE | re.DOTALL)
    return [line for block in blocks for line in block.splitlines() if line.strip() and not line.startswith("#")]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def shell_env() -> dict:
    bin_dir = Path(sys.executable).parent
    assert (bin_dir / "tiptrack").exists(), f"tiptrack is not installed beside {sys.executable} (pip install -e .)"
    return dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", PYTHONPATH=str(REPO),
                PYTHONUNBUFFERED="1")


def run_line(line: str, folder: Path) -> str:
    done = subprocess.run(["bash", "-euo", "pipefail", "-c", line], cwd=folder, env=shell_env(), capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, f"{line}\nexit {done.returncode}\n{done.stdout}\n{done.stderr}"
    return done.stdout


def serve_until_it_answers(line: str, folder: Path) -> str:
    port = free_port()
    command = line.replace("--port 8080", f"--port {port}")
    assert command != line, "the README's serve line names --port 8080"
    log = folder / "serve.log"
    with open(log, "w") as output:
        process = subprocess.Popen(["bash", "-c", f"exec {command}"], cwd=folder, env=shell_env(), stdout=output,
                                   stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while True:
            assert process.poll() is None, f"{line} ended:\n{log.read_text()}"
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=5) as response:
                    if response.status == 200:
                        break
            except OSError:
                pass
            assert time.monotonic() < deadline, f"the review UI did not answer on port {port}:\n{log.read_text()}"
            time.sleep(0.5)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=30)
    return log.read_text()


def test_the_quickstart_and_reviewer_commands_work_as_pasted(tmp_path):
    quickstart = bash_lines("Quickstart on your own data")
    assert [line.split()[1] for line in quickstart if line.startswith("tiptrack ")] == [
        "synth", "reconcile", "propose", "reviewers", "serve", "export"]
    outputs = {}
    for line in quickstart:
        outputs[line] = serve_until_it_answers(line, tmp_path) if line.startswith("tiptrack serve") else run_line(line, tmp_path)

    cases = sorted(p.name for p in (tmp_path / "runs").iterdir() if p.is_dir())
    assert cases == ["case_000", "case_001"]
    reconciled = json.loads((tmp_path / "case_000.json").read_text())
    assert len(reconciled["decisions"]) == reconciled["frames"] == 30
    add = next(out for line, out in outputs.items() if line.startswith("tiptrack reviewers add"))
    assert re.search(r"^sign-in link: http://127\.0\.0\.1:8080/\?key=\S+$", add, re.MULTILINE)
    serve_log = next(out for line, out in outputs.items() if line.startswith("tiptrack serve"))
    assert "review UI: http://127.0.0.1:" in serve_log

    dataset = tmp_path / "my-dataset"
    manifest = json.loads((dataset / "manifest.json").read_text())
    assert manifest["format"] == "coco"
    coco = [json.loads((dataset / "annotations" / f"{split}.json").read_text()) for split in ("train", "val", "test")]
    assert {video["name"] for data in coco for video in data["videos"]} == set(cases)
    assert sum(len(data["annotations"]) for data in coco) > 0

    from annotations.store import Workspace

    with Workspace.open(tmp_path / "my-workspace") as workspace:
        assert sorted(case.name for case in workspace.cases()) == cases
        assert any(state.proposal is not None for state in workspace.frame_states("case_000"))

    for line in bash_lines("Reviewers"):
        run_line(line, tmp_path)
    with Workspace.open(tmp_path / "my-workspace") as workspace:
        assert sorted(reviewer.name for reviewer in workspace.reviewers()) == ["alice", "carol"]
