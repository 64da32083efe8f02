"""``tiptrack import``: creates the workspace, reconciles, and re-imports without losing decisions."""

from __future__ import annotations

from annotations.store import Workspace
from app.cli import main
from labelled_case import BOX, save_labelme, write_case


def import_case(workspace, case, *options):
    return main(["import", str(workspace), "--sequence", str(case["sequence"]), "--a", str(case["a"]),
                 "--b", str(case["b"]), *options])


def test_import_creates_the_workspace_and_reconciles(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    workspace = tmp_path / "ws"
    assert import_case(workspace, case, "--case", "run1") == 0
    out = capsys.readouterr().out
    assert "added case 'run1'" in out and "confirmed 1" in out and "disagreement 1" in out
    with Workspace.open(workspace) as ws:
        (info,) = ws.cases()
        assert info.name == "run1" and info.frames == 6 and info.annotator_a == "annotator_a"
        states = ws.frame_states("run1")
        assert [s.status for s in states] == ["confirmed", "disagreement", "single_a", "single_b", "confirmed_absent",
                                              "unlabeled"]
        assert states[0].frame_key == "frame_0000.png"


def test_reimport_is_idempotent_and_keeps_decisions(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    workspace = tmp_path / "ws"
    assert import_case(workspace, case) == 0
    sources = {path: path.read_bytes() for path in sorted(case["a"].parent.rglob("*.json"))}
    with Workspace.open(workspace) as ws:
        (name,) = [c.name for c in ws.cases()]
        assert name == "frames"  # default: the sequence folder's name
        ws.decide(name, 1, "dr_c", "accept_a", reason="B marked the catheter")
        counts = ws.row_counts()
    assert import_case(workspace, case) == 0
    assert "up to date" in capsys.readouterr().out
    with Workspace.open(workspace) as ws:
        assert ws.row_counts() == counts

    save_labelme(case["b"], 1, BOX.translated(0.5, 0))  # B corrects frame 1
    assert import_case(workspace, case) == 0
    out = capsys.readouterr().out
    assert "1 reading(s) changed" in out and "1 decision(s) need re-review" in out
    with Workspace.open(workspace) as ws:
        state = ws.frame_state(name, 1)
        assert state.status == "adjudicated" and state.decided_by == "dr_c" and state.needs_rereview
        assert state.b == BOX.translated(0.5, 0)
    # The annotator files were only read.
    unchanged = {path: data for path, data in sources.items() if path.name != "frame_0001.json" or "annotator_a" in str(path)}
    assert all(path.read_bytes() == data for path, data in unchanged.items())


def test_import_of_a_missing_sequence_is_exit_2(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    case["sequence"] = tmp_path / "nothing_here"
    assert import_case(tmp_path / "ws", case) == 2
    assert capsys.readouterr().err.startswith("tiptrack: error: no such file or folder")
    assert not (tmp_path / "ws").exists()


def test_threshold_options_apply_and_are_kept(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    workspace = tmp_path / "ws"
    assert import_case(workspace, case, "--case", "run1", "--max-center-px", "40", "--min-iou", "0") == 0
    with Workspace.open(workspace) as ws:
        assert ws.frame_state("run1", 1).status == "confirmed"
    assert import_case(workspace, case, "--case", "run1") == 0  # no threshold options: the case keeps its own
    with Workspace.open(workspace) as ws:
        assert ws.case("run1").thresholds.max_center_px == 40
    assert import_case(workspace, case, "--case", "run1", "--max-center-px", "3") == 0
    with Workspace.open(workspace) as ws:
        assert ws.frame_state("run1", 1).status == "disagreement"
        assert [e.action for e in ws.audit_log("run1")].count("update_case") == 1
