"""Acknowledged actions survive kill -9 of the server process."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from tests.e2e.review_page import ReviewPage

REPO_ROOT = Path(__file__).resolve().parents[2]


def start_server(workspace: Path, log: Path) -> tuple[subprocess.Popen, str]:
    with open(log, "w") as output:  # a file, not a pipe: nobody must keep reading it
        process = subprocess.Popen(
            [sys.executable, "-m", "app", "serve", str(workspace), "--port", "0"],
            cwd=REPO_ROOT, stdout=output, stderr=subprocess.STDOUT, text=True,
        )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        match = re.search(r"review UI: (http://\S+)", log.read_text())
        if match:
            return process, match.group(1)
        time.sleep(0.1)
    process.kill()
    raise AssertionError(f"the server did not print its URL:\n{log.read_text()}")


def test_actions_survive_sigkill(workspace_dir, new_page, tmp_path):
    from annotations.store import Workspace

    process, url = start_server(workspace_dir, tmp_path / "first.log")
    try:
        ui = ReviewPage(new_page(), url).open()
        ui.sign_in("carol")
        with Workspace.open(workspace_dir) as workspace:
            case = workspace.cases()[0].name
            states = workspace.frame_states(case)
        with_consensus = [s.frame for s in states if s.status == "confirmed"][:2]  # the readers agree
        acknowledged = []
        for frame in with_consensus:
            ui.go_to_frame(frame)
            ui.expect_text(f"frame {frame} of")
            ui.click("Accept consensus")
            ui.expect_text(f"Saved: accept consensus, frame {frame}")
            acknowledged.append((frame, "accept_consensus"))
        ui.click("Tip not visible")
        ui.expect_text(f"Saved: tip not visible, frame {with_consensus[-1]}")
        acknowledged[-1] = (with_consensus[-1], "not_visible")
    finally:
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL

    process, url = start_server(workspace_dir, tmp_path / "second.log")
    try:
        with Workspace.open(workspace_dir) as workspace:
            for frame, action in acknowledged:
                state = workspace.frame_state(case, frame)
                assert (state.action, state.decided_by) == (action, "carol")
            decided = [(e.frame, e.after["action"]) for e in workspace.audit_log(case) if e.action == "decide"]
            assert decided == [(with_consensus[0], "accept_consensus"), (with_consensus[1], "accept_consensus"),
                               (with_consensus[1], "not_visible")]
        # The restarted server shows them too.
        ui = ReviewPage(new_page(), url).open()
        ui.sign_in("dave")
        ui.go_to_frame(with_consensus[0])
        ui.expect_text("by carol")
    finally:
        process.kill()
        process.wait(timeout=30)
