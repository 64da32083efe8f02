"""The workspace store on a real SQLite file: import rules, review, undo/redo, audit log."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from annotations.boxes import Box
from annotations.errors import BadInputError, ConflictError
from annotations.protocol import Thresholds
from annotations.readings import Problem, Reading
from annotations.schema import SCHEMA_VERSION
from annotations.store import SequenceFacts, Workspace

FACTS = SequenceFacts(path="/data/run.dcm", frames=6, height=512, width=512, pixel_spacing_mm=0.25,
                      spacing_source="ImagerPixelSpacing", frame_time_ms=66.7,
                      frame_keys=tuple(f"1.2.3:{i}" for i in range(6)))
BOX = Box.from_center(100, 100, 12)


def reading(frame: int, who: str, box: Box | None, version: str = "1") -> Reading:
    boxes = () if box is None else (box,)
    return Reading(frame=frame, file=f"annotator_{who}/frame_{frame:04d}.json", checksum=f"{who}-{frame}-{version}", boxes=boxes)


def annotations_for_case():
    """Frame 0 confirmed, 1 disagreement, 2 single A, 3 single B, 4 absent for both, 5 nothing."""
    a = {0: reading(0, "a", BOX), 1: reading(1, "a", BOX), 2: reading(2, "a", BOX), 4: reading(4, "a", None)}
    b = {0: reading(0, "b", BOX.translated(1, 0)), 1: reading(1, "b", BOX.translated(25, 0)), 3: reading(3, "b", BOX),
         4: reading(4, "b", None)}
    return a, b


def import_case(workspace, a, b, **options):
    return workspace.import_readings("case1", FACTS, a, b, a_dir="/data/annotator_a", b_dir="/data/annotator_b",
                                     annotator_a="dr_a", annotator_b="dr_b", imported_by="tester", **options)


@pytest.fixture
def workspace(tmp_path):
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        import_case(ws, *annotations_for_case())
        yield ws


def test_open_needs_an_existing_workspace_unless_creating(tmp_path):
    with pytest.raises(BadInputError, match="not a tiptrack workspace"):
        Workspace.open(tmp_path / "missing")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "tiptrack.sqlite").write_bytes(b"not a database at all" * 100)
    with pytest.raises(BadInputError, match="cannot open"):
        Workspace.open(tmp_path / "junk")


def test_database_settings_and_schema_version(workspace):
    connection = sqlite3.connect(workspace.path)
    assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert connection.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    connection.close()


def test_a_newer_schema_is_refused(tmp_path):
    Workspace.open(tmp_path / "ws", create=True).close()
    connection = sqlite3.connect(tmp_path / "ws" / "tiptrack.sqlite")
    connection.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    connection.close()
    with pytest.raises(BadInputError, match="upgrade tiptrack"):
        Workspace.open(tmp_path / "ws")


def test_import_stores_cases_and_protocol_states(workspace):
    (info,) = workspace.cases()
    assert (info.name, info.frames, info.pixel_spacing_mm, info.annotator_a) == ("case1", 6, 0.25, "dr_a")
    states = workspace.frame_states("case1")
    assert [s.status for s in states] == ["confirmed", "disagreement", "single_a", "single_b", "confirmed_absent", "unlabeled"]
    assert states[0].box == Box.from_center(100.5, 100, 12) and states[0].source == "consensus"
    assert states[0].frame_key == "1.2.3:0"
    assert states[4].visible is False and states[4].box is None
    assert [s.frame for s in workspace.review_queue("case1")] == [1, 2, 3, 5]
    assert workspace.frame_state("case1", 1).flags == ("disagreement",)
    with pytest.raises(BadInputError, match="no frame 9"):
        workspace.frame_state("case1", 9)
    with pytest.raises(BadInputError, match="no case named"):
        workspace.frame_states("other")


def test_reimport_of_unchanged_files_adds_no_rows(workspace):
    counts = workspace.row_counts()
    result = import_case(workspace, *annotations_for_case())
    assert not result.created and not result.changed
    assert workspace.row_counts() == counts
    assert result.summary == {"confirmed": 1, "disagreement": 1, "single_a": 1, "single_b": 1, "unlabeled": 1,
                              "confirmed_absent": 1}


def test_reimport_with_changed_files_updates_readings_and_keeps_decisions(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a", reason="B marked the catheter")
    workspace.decide("case1", 2, "dr_c", "confirm")
    a, b = annotations_for_case()
    b[1] = reading(1, "b", BOX.translated(0.5, 0), version="2")  # B fixed frame 1
    a[0] = reading(0, "a", BOX.translated(-0.5, 0), version="2")  # undecided frame: simply recomputed
    del a[2]  # the reading the second reader confirmed is gone
    result = import_case(workspace, a, b)
    assert (result.readings_updated, result.readings_removed, result.readings_added) == (2, 1, 0)
    assert result.changed_frames == [0, 1, 2]
    assert result.needs_rereview == [1, 2]
    frame1 = workspace.frame_state("case1", 1)
    assert frame1.status == "adjudicated" and frame1.box == BOX and frame1.decided_by == "dr_c"
    assert frame1.needs_rereview and frame1.severity > 0
    assert frame1.b == BOX.translated(0.5, 0)
    assert workspace.frame_state("case1", 2).needs_rereview
    assert not workspace.frame_state("case1", 0).needs_rereview
    assert {s.frame for s in workspace.review_queue("case1")[:2]} == {1, 2}
    # Deciding again clears the flag; the history keeps both decisions.
    workspace.decide("case1", 1, "dr_c", "accept_consensus")
    assert not workspace.frame_state("case1", 1).needs_rereview
    changes = [e for e in workspace.audit_log("case1") if e.action == "reading_changed"]
    assert [(e.frame, e.after["needs_rereview"]) for e in changes] == [(0, False), (1, True), (2, True)]
    assert changes[1].before["annotator_b"]["checksum"] == "b-1-1"


def test_thresholds_are_kept_on_reimport_unless_given(workspace):
    assert workspace.case("case1").thresholds == Thresholds()
    import_case(workspace, *annotations_for_case(), thresholds=Thresholds(max_center_mm=10, min_iou=0.0, max_size_ratio=5))
    assert workspace.frame_state("case1", 1).status == "confirmed"
    import_case(workspace, *annotations_for_case())
    assert workspace.case("case1").thresholds.max_center_mm == 10


def test_reimport_with_another_frame_count_is_refused(workspace):
    facts = SequenceFacts(path="/data/run.dcm", frames=7, height=512, width=512)
    with pytest.raises(BadInputError, match="another name"):
        workspace.import_readings("case1", facts, {}, {}, a_dir="a", b_dir="b")


def test_one_person_behind_both_folders_is_refused_and_nothing_is_stored(tmp_path):
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        a, b = annotations_for_case()
        with pytest.raises(BadInputError, match="both 'Dr Lee'; double confirmation needs two readers"):
            ws.import_readings("case1", FACTS, a, b, a_dir="/data/lee_monday", b_dir="/data/lee_tuesday",
                               annotator_a="Dr Lee", annotator_b="dr lee ")
        assert ws.cases() == []


def test_problems_are_kept_with_the_case(tmp_path):
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        problem = Problem("annotator_b/frame_0003.json", "not JSON")
        mismatch = Problem("annotator_b/frame_0004.json", "imageHeight 480 does not match the sequence (512)")
        result = import_case(ws, {}, {}, problems=[problem, mismatch])
        assert result.problems == [problem, mismatch]
        assert ws.case("case1").problems == (problem, mismatch)
        assert ws.frame_state("case1", 4).flags == ("image_size_mismatch", "no_reader")
        assert ws.frame_state("case1", 3).flags == ("no_reader",)


def test_decide_actions_and_their_labels(workspace):
    state = workspace.decide("case1", 1, "dr_c", "accept_b")
    assert (state.status, state.box, state.source, state.decided_by) == ("adjudicated", BOX.translated(25, 0), "annotator_b", "dr_c")
    assert state.severity == 0 and state.decision_id is not None
    drawn = workspace.decide("case1", 3, "dr_c", "draw", box=Box(90, 90, 101, 101), reason="tip is left of B's box")
    assert drawn.box == Box(90, 90, 101, 101) and drawn.reason == "tip is left of B's box"
    hidden = workspace.decide("case1", 5, "dr_c", "not_visible")
    assert hidden.box is None and hidden.visible is False and hidden.status == "adjudicated"
    second = workspace.decide("case1", 2, "dr_b", "confirm")
    assert (second.status, second.box, second.source) == ("second_reader", BOX, "annotator_a")


def test_impossible_actions_raise_and_leave_no_trace(workspace):
    counts = workspace.row_counts()
    with pytest.raises(BadInputError, match="annotator A drew no box"):
        workspace.decide("case1", 3, "dr_c", "accept_a")
    with pytest.raises(BadInputError, match="cannot confirm"):
        workspace.decide("case1", 2, "dr_a", "confirm")
    with pytest.raises(BadInputError, match="no tracker proposal"):
        workspace.decide("case1", 1, "dr_c", "accept_proposal")
    assert workspace.row_counts() == counts


def test_a_stale_revision_is_a_conflict(workspace):
    seen = workspace.frame_state("case1", 1)
    workspace.decide("case1", 1, "dr_c", "accept_a", expected_revision=seen.revision)
    with pytest.raises(ConflictError, match="changed since you saw it") as caught:
        workspace.decide("case1", 1, "dr_d", "accept_b", expected_revision=seen.revision)
    assert "dr_c" in str(caught.value)
    assert workspace.frame_state("case1", 1).box == BOX


def test_undo_and_redo_per_reviewer(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    workspace.decide("case1", 3, "dr_c", "accept_b")
    workspace.decide("case1", 2, "dr_d", "confirm")
    assert workspace.undo("case1", "dr_c").frame == 3
    assert workspace.frame_state("case1", 3).status == "single_b"
    assert workspace.frame_state("case1", 2).status == "second_reader"  # dr_d's decision untouched
    assert workspace.undo("case1", "dr_c").frame == 1
    assert workspace.frame_state("case1", 1).status == "disagreement"
    assert workspace.undo("case1", "dr_c") is None
    assert workspace.redo("case1", "dr_c").frame == 1
    assert workspace.frame_state("case1", 1).status == "adjudicated"
    assert workspace.redo("case1", "dr_c").frame == 3
    assert workspace.redo("case1", "dr_c") is None
    actions = [e.action for e in workspace.audit_log("case1")]
    assert actions.count("undo") == 2 and actions.count("redo") == 2
    assert workspace.row_counts()["decisions"] == 3  # history is never deleted


def test_a_new_decision_ends_redo(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    workspace.undo("case1", "dr_c")
    workspace.decide("case1", 3, "dr_c", "accept_b")
    assert workspace.redo("case1", "dr_c") is None


def test_undo_refuses_when_someone_else_decided_since(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    workspace.decide("case1", 1, "dr_d", "accept_b")
    with pytest.raises(ConflictError, match="decided again by dr_d"):
        workspace.undo("case1", "dr_c")
    workspace.undo("case1", "dr_d")
    assert workspace.frame_state("case1", 1).decided_by == "dr_c"  # the earlier decision is in force again


def test_redo_refuses_when_the_frame_changed_since_the_undo(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    workspace.undo("case1", "dr_c")
    workspace.decide("case1", 1, "dr_d", "accept_b")
    with pytest.raises(ConflictError, match="changed since your undo"):
        workspace.redo("case1", "dr_c")
    assert workspace.frame_state("case1", 1).decided_by == "dr_d"


def test_audit_log_is_append_only(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    entry = workspace.audit_log("case1")[-1]
    assert (entry.who, entry.action, entry.frame) == ("dr_c", "decide", 1)
    assert entry.before["status"] == "disagreement" and entry.after["status"] == "adjudicated"
    connection = sqlite3.connect(workspace.path)
    with pytest.raises(sqlite3.DatabaseError, match="append-only"):
        connection.execute("UPDATE audit_log SET who = 'someone else'")
    with pytest.raises(sqlite3.DatabaseError, match="append-only"):
        connection.execute("DELETE FROM audit_log")
    connection.close()
    assert workspace.audit_log("case1")[-1] == entry


def test_proposals_are_readings_not_labels(workspace):
    stored = workspace.store_proposals("case1", "siamese-1.0", [
        (3, Box.from_center(101, 100, 12), 0.35, ["low_confidence"]),
        (0, Box.from_center(130, 100, 12), 0.9, ["tracker_deviation"]),
    ])
    assert stored == 2
    frame3 = workspace.frame_state("case1", 3)
    assert frame3.status == "single_b" and frame3.box is None
    assert frame3.proposal.confidence == 0.35 and frame3.proposal.model_version == "siamese-1.0"
    assert set(frame3.flags) == {"single_reader", "low_confidence"}
    frame0 = workspace.frame_state("case1", 0)
    assert frame0.status == "confirmed" and frame0.flags == ("tracker_deviation",) and frame0.severity > 0
    # The same proposals again change nothing.
    assert workspace.store_proposals("case1", "siamese-1.0", [(3, Box.from_center(101, 100, 12), 0.35, ["low_confidence"])]) == 0
    accepted = workspace.decide("case1", 3, "dr_c", "accept_proposal")
    assert (accepted.status, accepted.box, accepted.source) == ("adjudicated", Box.from_center(101, 100, 12), "proposal")
    with pytest.raises(BadInputError, match="outside"):
        workspace.store_proposals("case1", "siamese-1.0", [(2, BOX, 1.5, [])])


def test_reconciled_view(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a", reason="B is on the catheter")
    (case,) = workspace.reconciled_cases()
    assert (case.name, case.frames, case.pixel_spacing_mm) == ("case1", 6, 0.25)
    by_frame = {label.frame: label for label in case.labels}
    assert by_frame[0].trusted and by_frame[0].source == "consensus" and by_frame[0].box is not None
    assert by_frame[1].trusted and by_frame[1].box == BOX and by_frame[1].reviewer == "dr_c"
    assert by_frame[1].reason == "B is on the catheter"
    assert not by_frame[2].trusted and by_frame[2].box is None
    assert by_frame[4].trusted and by_frame[4].box is None and not by_frame[4].visible
    assert case.thresholds["max_center_mm"] == 1.0


def test_concurrent_reviewers_from_threads(workspace):
    errors = []

    def review(name: str):
        try:
            for _ in range(5):
                state = workspace.frame_state("case1", 1)
                try:
                    workspace.decide("case1", 1, name, "accept_a", expected_revision=state.revision)
                except ConflictError:
                    pass
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=review, args=(f"dr_{i}",)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    decisions = [e for e in workspace.audit_log("case1") if e.action == "decide"]
    assert workspace.frame_state("case1", 1).revision == 1 + len(decisions)


def test_a_second_process_sees_committed_decisions(workspace):
    workspace.decide("case1", 1, "dr_c", "accept_a")
    with Workspace.open(workspace.folder) as other:
        assert other.frame_state("case1", 1).decided_by == "dr_c"


def test_a_drawn_box_is_clipped_to_the_image_and_may_be_given_as_a_list(workspace):
    state = workspace.decide("case1", 5, " dr_c ", "draw", box=[505.0, 10.0, 517.0, 22.0])
    assert state.box == Box(505, 10, 512, 22) and state.decided_by == "dr_c"
    with pytest.raises(BadInputError, match="not a box"):
        workspace.decide("case1", 5, "dr_c", "draw", box=[3, 2, 1])


def test_the_store_refuses_the_consensus_of_readers_who_disagree(workspace):
    """Frame 1: B's box is 25 px (6.25 mm) from A's. The refusal names the thresholds missed; nothing is written."""
    decisions = workspace.row_counts()["decisions"]
    with pytest.raises(BadInputError, match=r"disagree: centres 6.2 mm apart \(at most 1 mm\); IoU 0.00"):
        workspace.decide("case1", 1, "dr_c", "accept_consensus")
    assert workspace.row_counts()["decisions"] == decisions
    assert workspace.decide("case1", 0, "dr_c", "accept_consensus").source == "consensus"  # frame 0 agrees
    refused = workspace.refusals("case1", 1, "dr_c", ["accept_a", "accept_b", "accept_consensus", "accept_proposal",
                                                      "confirm", "not_visible", "draw"])
    assert set(refused) == {"accept_consensus", "accept_proposal", "confirm"}
    assert refused["accept_consensus"].startswith("annotators A and B disagree")
    assert set(workspace.refusals("case1", 1, "dr_a", ["accept_a", "accept_b"])) == {"accept_a"}  # A's own box


def test_move_and_resize_are_recorded_as_such(workspace):
    workspace.decide("case1", 5, "dr_c", "draw", box=BOX)
    moved = workspace.decide("case1", 5, "dr_c", "move", box=BOX.translated(3, 0))
    assert (moved.action, moved.box, moved.source) == ("move", BOX.translated(3, 0), "reviewer")
    resized = workspace.decide("case1", 5, "dr_c", "resize", box=Box(97, 94, 110, 108))
    assert resized.action == "resize"
    assert [e.after["action"] for e in workspace.audit_log("case1") if e.action == "decide"] == ["draw", "move", "resize"]


def test_a_batch_is_decided_all_or_none_and_undone_as_one(workspace):
    workspace.store_proposals("case1", "siamese-test", [(frame, BOX, 0.95, ()) for frame in (1, 2, 3, 5)])
    seen = {frame: workspace.frame_state("case1", frame).revision for frame in (1, 2, 3, 5)}
    workspace.decide("case1", 4, "dr_c", "not_visible")
    decisions = workspace.row_counts()["decisions"]
    # One frame changed since the reviewer saw it: nothing of the batch is written.
    workspace.decide("case1", 3, "dr_d", "accept_b")
    with pytest.raises(ConflictError, match=r"1 of the 4 frames changed since you saw them \(frames 3\)"):
        workspace.decide_batch("case1", "dr_c", "accept_proposal", seen)
    assert workspace.row_counts()["decisions"] == decisions + 1
    seen[3] = workspace.frame_state("case1", 3).revision
    with pytest.raises(BadInputError, match="needs a box"):
        workspace.decide_batch("case1", "dr_c", "draw", seen)
    states = workspace.decide_batch("case1", "dr_c", "accept_proposal", seen, reason="played through")
    assert [s.frame for s in states] == [1, 2, 3, 5]
    assert all(s.action == "accept_proposal" and s.box == BOX and s.decided_by == "dr_c" for s in states)
    assert workspace.history("case1", "dr_c") == ((1, 2, 3, 5), ())
    batches = {e.after["batch"] for e in workspace.audit_log("case1") if e.action == "decide" and e.frame in seen
               and e.who == "dr_c"}
    assert len(batches) == 1 and None not in batches
    # One undo takes the whole batch back; the decision before it stays; one redo brings the batch back.
    assert workspace.undo("case1", "dr_c").frame == 1
    assert [workspace.frame_state("case1", f).decided_by for f in (1, 2, 3, 5)] == [None, None, "dr_d", None]
    assert workspace.frame_state("case1", 4).action == "not_visible"
    assert workspace.history("case1", "dr_c") == ((4,), (1, 2, 3, 5))
    assert workspace.redo("case1", "dr_c").frame == 1
    assert all(workspace.frame_state("case1", f).decided_by == "dr_c" for f in (1, 2, 3, 5))
    # Someone deciding one frame of the batch since blocks its undo (that frame is theirs), as for one decision.
    workspace.decide("case1", 2, "dr_d", "not_visible")
    with pytest.raises(ConflictError, match="frame 2 was decided again by dr_d"):
        workspace.undo("case1", "dr_c")
    assert workspace.frame_state("case1", 5).decided_by == "dr_c"


def test_redo_of_a_batch_refuses_when_one_of_its_frames_changed(workspace):
    workspace.store_proposals("case1", "siamese-test", [(frame, BOX, 0.95, ()) for frame in (2, 3)])
    seen = {frame: workspace.frame_state("case1", frame).revision for frame in (2, 3)}
    workspace.decide_batch("case1", "dr_c", "accept_proposal", seen)
    workspace.undo("case1", "dr_c")
    workspace.decide("case1", 3, "dr_d", "accept_b")
    with pytest.raises(ConflictError, match="frame 3 changed since your undo"):
        workspace.redo("case1", "dr_c")
    assert workspace.frame_state("case1", 2).decided_by is None
    assert workspace.history("case1", "dr_c") == ((), ())


def test_data_version_changes_with_commits_of_other_processes(workspace):
    version = workspace.data_version()
    workspace.decide("case1", 1, "dr_c", "accept_a")
    assert workspace.data_version() == version  # its own commits are told by the caller
    with Workspace.open(workspace.folder) as other:
        other.decide("case1", 2, "dr_d", "confirm")
    assert workspace.data_version() != version


def test_a_workspace_of_the_first_schema_is_migrated(tmp_path):
    from annotations.schema import MIGRATIONS, _statements

    folder = tmp_path / "old"
    folder.mkdir()
    connection = sqlite3.connect(folder / "tiptrack.sqlite")
    for statement in _statements(MIGRATIONS[0]):
        connection.execute(statement)
    connection.execute("PRAGMA user_version=1")
    connection.commit()
    connection.close()
    with Workspace.open(folder) as workspace:
        import_case(workspace, *annotations_for_case())
        workspace.decide("case1", 1, "dr_c", "accept_a")
        assert workspace.undo("case1", "dr_c").frame == 1
