"""A workspace that cannot take a write says so (StorageError) and keeps what it had."""

from __future__ import annotations

import pytest

from annotations.errors import StorageError
from annotations.store import SequenceFacts, Workspace
from tests.annotations.test_store import BOX, annotations_for_case, import_case, reading


def test_a_full_database_refuses_the_action_and_keeps_everything_before_it(tmp_path):
    with Workspace.open(tmp_path / "ws", create=True) as workspace:
        import_case(workspace, *annotations_for_case())
        before = workspace.row_counts()
        # SQLite's own "database or disk is full", as on a full disk: no page beyond those in use.
        pages = workspace._connection.execute("PRAGMA page_count").fetchone()[0]
        workspace._connection.execute(f"PRAGMA max_page_count = {pages}")
        many = {frame: reading(frame, "a", BOX.translated(frame, 0), version="x" * 2000) for frame in range(400)}
        facts = SequenceFacts(path="/data/big.dcm", frames=400, height=512, width=512)
        with pytest.raises(StorageError, match="cannot save to the workspace \\(database or disk is full\\)"):
            workspace.import_readings("big", facts, many, {}, a_dir="a", b_dir="b")
        assert workspace.row_counts() == before
        assert [case.name for case in workspace.cases()] == ["case1"]
