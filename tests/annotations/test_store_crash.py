"""Nothing acknowledged is lost: kill -9 a real process in the middle of a stream of decisions."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
from pathlib import Path

from annotations.boxes import Box
from annotations.readings import Reading
from annotations.store import SequenceFacts, Workspace

REPO_ROOT = Path(__file__).resolve().parents[2]
FRAMES = 40

# The child decides frame after frame, forever, and prints each decision id once
# decide() has returned: that line is the acknowledgement.
CHILD = textwrap.dedent(
    """
    import itertools, sys
    from annotations.boxes import Box
    from annotations.store import Workspace

    workspace = Workspace.open(sys.argv[1])
    print("ready", flush=True)
    for step in itertools.count():
        frame = step % {frames}
        box = Box.from_center(100 + step % 7, 100, 12)
        state = workspace.decide("crash", frame, "dr_kill", "draw", box=box, reason=f"step {{step}}")
        print(state.decision_id, flush=True)
    """
).format(frames=FRAMES)


def test_every_acknowledged_decision_survives_kill_9(tmp_path):
    facts = SequenceFacts(path="/data/run.dcm", frames=FRAMES, height=512, width=512)
    box = Box.from_center(100, 100, 12)
    readings = {i: Reading(i, f"annotator_a/frame_{i:04d}.json", f"a{i}", (box,)) for i in range(FRAMES)}
    with Workspace.open(tmp_path / "ws", create=True) as workspace:
        workspace.import_readings("crash", facts, readings, {}, a_dir="a", b_dir="b")

    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(tmp_path / "ws")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True, cwd=REPO_ROOT,
    )
    acknowledged = []
    try:
        assert child.stdout.readline().strip() == "ready", child.stderr.read()
        while len(acknowledged) < 60:
            line = child.stdout.readline()
            assert line, f"the child stopped early: {child.stderr.read()}"
            acknowledged.append(int(line))
        # Kill while it is still deciding (it never stops on its own).
        os.kill(child.pid, signal.SIGKILL)
        # Whatever it printed before dying was acknowledged too.
        acknowledged += [int(line) for line in child.stdout.read().split()]
    finally:
        child.kill()
        child.wait()
    assert child.returncode == -signal.SIGKILL

    with Workspace.open(tmp_path / "ws") as workspace:
        decisions = [e for e in workspace.audit_log("crash") if e.action == "decide"]
        recorded = {entry.after["decision_id"] for entry in decisions}
        assert set(acknowledged) <= recorded
    connection = sqlite3.connect(tmp_path / "ws" / "tiptrack.sqlite")
    stored = {row[0] for row in connection.execute("SELECT id FROM decisions WHERE reviewer = 'dr_kill'")}
    connection.close()
    assert len(acknowledged) >= 60 and set(acknowledged) <= stored
    with Workspace.open(tmp_path / "ws") as workspace:
        # The last acknowledged decision of each frame is in force (or a later one that was not acknowledged).
        last = acknowledged[-1]
        frame = (len(acknowledged) - 1) % FRAMES
        state = workspace.frame_state("crash", frame)
        assert state.decision_id >= last and state.decided_by == "dr_kill"
