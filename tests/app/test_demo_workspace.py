"""The demo workspace: synthetic cases imported into a real SQLite workspace, every target device among them."""

from __future__ import annotations

import json

from annotations.store import Workspace
from annotations.synthetic.targets import TARGETS
from app.commands.demo import DEMO_CASES, build_demo_workspace


def test_the_demo_shows_every_target_device_and_is_built_once(tmp_path):
    folder = build_demo_workspace(tmp_path / "demo", cases=DEMO_CASES, frames=2, size=64)
    index = json.loads((folder / "sources" / "dataset.json").read_text())
    assert sorted(entry["target"] for entry in index["cases"]) == sorted(TARGETS)
    with Workspace.open(folder) as workspace:
        assert len(workspace.cases()) == DEMO_CASES
    before = (folder / "tiptrack.sqlite").stat().st_mtime_ns
    build_demo_workspace(folder, cases=DEMO_CASES, frames=2, size=64)  # kept as it is
    assert (folder / "tiptrack.sqlite").stat().st_mtime_ns == before
