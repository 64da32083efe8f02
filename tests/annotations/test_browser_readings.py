"""Readings drawn in the browser, in the store: reconciled as files are, kept by re-imports, met by
files under one rule (the newer reading of a side counts), and never adjudicated by their reader.
Files are real LabelMe files written with labelme's own writer, read through the import."""

from __future__ import annotations

import pytest

from annotations.boxes import Box
from annotations.case_files import read_case_files
from annotations.errors import BadInputError, ConflictError
from annotations.readings import NO_READING
from annotations.roster import ADJUDICATOR, REVIEWER, Role
from annotations.store import Workspace
from tests.app.labelled_case import A_BOXES, B_BOXES, BOX, FRAMES, save_labelme, write_case

CASE = "run1"


def import_folders(workspace, case, **options):
    files = read_case_files(case["sequence"], case["a"], case["b"])
    return workspace.import_files(CASE, files, **options)


@pytest.fixture
def empty_case(tmp_path):
    """A run with two empty annotator folders, dr_a and dr_b its annotators, dr_c an adjudicator and
    dr_r a reviewer on the roster."""
    case = write_case(tmp_path / "case")
    for folder in (case["a"], case["b"]):
        for path in folder.glob("*.json"):
            path.unlink()
    workspace = Workspace.open(tmp_path / "ws", create=True)
    workspace.add_reviewer("dr_a", [Role("annotator_a", CASE), Role(ADJUDICATOR)])
    workspace.add_reviewer("dr_b", [Role("annotator_b", CASE), Role(REVIEWER)])
    workspace.add_reviewer("dr_c", [Role(ADJUDICATOR)])
    workspace.add_reviewer("dr_r", [Role(REVIEWER)])
    assert import_folders(workspace, case).summary["unlabeled"] == FRAMES
    yield workspace, case
    workspace.close()


def read_in_browser(workspace, a_boxes, b_boxes):
    """Save A's and B's readings as the browser does ({frame: Box or None for "no tip"})."""
    for side, reader, boxes in (("annotator_a", "dr_a", a_boxes), ("annotator_b", "dr_b", b_boxes)):
        for frame, box in boxes.items():
            workspace.save_reading(CASE, frame, reader, side, [] if box is None else [box])


def test_browser_readings_are_reconciled_as_files_are(empty_case, tmp_path):
    workspace, _ = empty_case
    read_in_browser(workspace, A_BOXES, B_BOXES)
    with Workspace.open(tmp_path / "files_ws", create=True) as from_files:
        files_case = write_case(tmp_path / "files")  # the same boxes as LabelMe files
        import_folders(from_files, files_case, annotator_a="dr_a", annotator_b="dr_b")
        expected = from_files.comparisons(CASE)
    found = workspace.comparisons(CASE)
    assert [c.status for c in found] == ["confirmed", "disagreement", "single_a", "single_b", "confirmed_absent",
                                        "unlabeled"]
    for browser, files in zip(found, expected):
        assert (browser.status, browser.consensus, browser.flags, browser.severity) == \
               (files.status, files.consensus, files.flags, files.severity)
    states = workspace.frame_states(CASE)
    assert states[0].status == "confirmed" and states[0].box == states[0].consensus
    assert states[1].flags[0] == "disagreement" and states[1].box is None
    # Who read each frame, and how.
    origin = states[0].reading_a
    assert (origin.reader, origin.origin, origin.file) == ("dr_a", "browser", None) and origin.at
    assert states[4].reading_b.to_dict() == {"reader": "dr_b", "from": "browser"}  # "no tip" is a reading
    assert states[5].reading_a is None and states[5].reading_b is None
    with Workspace.open(tmp_path / "files_ws") as from_files:
        origin = from_files.frame_state(CASE, 0).reading_a
    assert (origin.reader, origin.origin, origin.file) == ("dr_a", "labelme", "annotator_a/frame_0000.json")


def test_the_store_keeps_the_reading_rows_as_an_import_does(empty_case):
    workspace, _ = empty_case
    before = workspace.row_counts()
    state = workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [BOX])
    assert workspace.row_counts()["readings"] == before["readings"] + 1
    assert workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [BOX]).revision == state.revision  # unchanged
    moved = workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [BOX.translated(2, 0)], expected_revision=state.revision)
    assert moved.a == BOX.translated(2, 0) and moved.revision == state.revision + 1
    assert workspace.row_counts()["readings"] == before["readings"] + 2  # the first one superseded, not overwritten
    with pytest.raises(ConflictError):
        workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [BOX], expected_revision=state.revision)
    with pytest.raises(BadInputError, match="lies outside the 256x256 frame"):
        workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [Box(300, 300, 310, 310)])
    assert [entry.action for entry in workspace.audit_log(CASE)][-2:] == ["save_reading", "save_reading"]


def test_a_reimport_keeps_browser_readings_and_a_new_file_takes_precedence(empty_case):
    workspace, case = empty_case
    read_in_browser(workspace, {0: BOX, 1: BOX}, {0: BOX.translated(1, 0)})
    counts = workspace.row_counts()
    result = import_folders(workspace, case)
    assert not result.changed and workspace.row_counts() == counts
    assert workspace.frame_state(CASE, 0).status == "confirmed"

    # An adjudicator decided frame 1 on A's browser reading; then A's LabelMe file for frames 0 and 1 arrives.
    workspace.decide(CASE, 1, "dr_c", "accept_a")
    save_labelme(case["a"], 0, BOX.translated(30, 0))
    save_labelme(case["a"], 1, BOX.translated(0.5, 0))
    result = import_folders(workspace, case)
    assert result.browser_replaced == [(0, "annotator_a"), (1, "annotator_a")]
    assert result.readings_updated == 2 and result.needs_rereview == [1]
    state = workspace.frame_state(CASE, 0)
    assert state.a == BOX.translated(30, 0) and state.status == "disagreement"
    assert state.reading_a.origin == "labelme" and state.reading_a.file == "annotator_a/frame_0000.json"
    assert workspace.frame_state(CASE, 1).needs_rereview
    changed = [entry for entry in workspace.audit_log(CASE) if entry.action == "reading_changed" and entry.frame == 0]
    assert changed[-1].before["annotator_a"]["file"] is None  # the browser reading, kept in the history
    assert changed[-1].after["annotator_a"]["file"] == "annotator_a/frame_0000.json"


def test_a_browser_reading_drawn_over_a_file_stands_until_the_file_changes(empty_case):
    workspace, case = empty_case
    save_labelme(case["b"], 3, BOX)
    import_folders(workspace, case)
    assert workspace.frame_state(CASE, 3).reading_b.origin == "labelme"
    workspace.save_reading(CASE, 3, "dr_b", "annotator_b", [BOX.translated(1, 1)])  # B corrects it in the browser
    assert not import_folders(workspace, case).changed  # the file is the one drawn over: the newer reading stands
    state = workspace.frame_state(CASE, 3)
    assert state.b == BOX.translated(1, 1) and state.reading_b.origin == "browser"

    save_labelme(case["b"], 3, BOX.translated(2, 2))  # the file changes: it is newer now
    result = import_folders(workspace, case)
    assert result.browser_replaced == [(3, "annotator_b")]
    assert workspace.frame_state(CASE, 3).b == BOX.translated(2, 2)


def test_a_reader_takes_back_a_reading_made_in_the_browser_but_not_a_file(empty_case):
    workspace, case = empty_case
    save_labelme(case["a"], 4, None)
    import_folders(workspace, case)
    state = workspace.save_reading(CASE, 2, "dr_a", "annotator_a", [BOX])
    with pytest.raises(BadInputError, match="dr_b is not annotator A"):
        workspace.withdraw_reading(CASE, 2, "dr_b", "annotator_a")
    state = workspace.withdraw_reading(CASE, 2, "dr_a", "annotator_a", expected_revision=state.revision)
    assert state.reading_a is None and state.status == "unlabeled" and "no_reader" in state.flags
    assert workspace.audit_log(CASE)[-1].action == "withdraw_reading"
    with pytest.raises(BadInputError, match="no reading of frame 2 to take back"):
        workspace.withdraw_reading(CASE, 2, "dr_a", "annotator_a")
    with pytest.raises(BadInputError, match="is the file annotator_a/frame_0004.json"):
        workspace.withdraw_reading(CASE, 4, "dr_a", "annotator_a")
    # Drawn over the file, then taken back: the file does not come back on the next import.
    workspace.save_reading(CASE, 4, "dr_a", "annotator_a", [BOX])
    workspace.withdraw_reading(CASE, 4, "dr_a", "annotator_a")
    assert not import_folders(workspace, case).changed
    assert workspace.frame_state(CASE, 4).reading_a is None


def test_no_reader_adjudicates_their_own_browser_reading(empty_case):
    workspace, _ = empty_case
    read_in_browser(workspace, {0: BOX, 1: BOX, 2: BOX}, {1: BOX.translated(25, 0), 3: BOX})
    counts = workspace.row_counts()
    # dr_a is an adjudicator too; frame 1 is a disagreement, frame 2 A's single reading.
    for frame, action, extra, message in (
        (1, "accept_a", {}, "dr_a drew this box and cannot adjudicate for it"),
        (1, "draw", {"box": BOX.translated(3, 0)}, "cannot draw the label of their own reading"),
        (2, "confirm", {}, "cannot confirm it: a second reader must"),
        (2, "not_visible", {}, "cannot mark the tip not visible on their own reading"),
    ):
        with pytest.raises(BadInputError, match=message):
            workspace.decide(CASE, frame, "dr_a", action, **extra)
    assert workspace.row_counts() == counts
    refusals = workspace.refusals(CASE, 1, "dr_a", ["accept_a", "accept_b", "accept_consensus"])
    assert set(refusals) == {"accept_a", "accept_consensus"}  # taking B's box is agreeing with B
    # The second reader's confirmation and the adjudicator's decision stay separate roles.
    with pytest.raises(BadInputError, match="dr_r is not an adjudicator"):
        workspace.decide(CASE, 1, "dr_r", "accept_b")
    assert workspace.decide(CASE, 2, "dr_r", "confirm").status == "second_reader"
    assert workspace.decide(CASE, 1, "dr_c", "accept_b").status == "adjudicated"
    assert workspace.decide(CASE, 3, "dr_a", "confirm").status == "second_reader"  # dr_a did not read frame 3


def test_a_team_without_labelme_files_makes_a_double_confirmed_dataset(empty_case):
    workspace, _ = empty_case
    tips = {frame: BOX.translated(4 * frame, 0) for frame in range(FRAMES)}
    read_in_browser(workspace, {**tips, 5: None}, {**{f: b.translated(0.5, 0.5) for f, b in tips.items()},
                                                   2: tips[2].translated(20, 0), 5: None})
    states = workspace.frame_states(CASE)
    assert [s.status for s in states] == ["confirmed", "confirmed", "disagreement", "confirmed", "confirmed",
                                          "confirmed_absent"]
    workspace.decide(CASE, 2, "dr_c", "accept_a", reason="B marked the catheter")
    (reconciled,) = workspace.reconciled_cases()
    assert all(label.trusted for label in reconciled.labels)
    assert reconciled.labels[2].source == "annotator_a" and reconciled.labels[2].reviewer == "dr_c"
    assert {(label.reading_a.reader, label.reading_a.origin) for label in reconciled.labels} == {("dr_a", "browser")}
    assert {(label.reading_b.reader, label.reading_b.origin) for label in reconciled.labels} == {("dr_b", "browser")}


def test_a_reader_checks_their_own_side_only_and_learns_nothing_of_the_other(empty_case):
    workspace, _ = empty_case
    seen = workspace.frame_state(CASE, 0)
    assert seen.reading_a is None
    workspace.save_reading(CASE, 0, "dr_b", "annotator_b", [BOX])  # B reads the frame meanwhile
    state = workspace.save_reading(CASE, 0, "dr_a", "annotator_a", [BOX], expected_reading=NO_READING)
    assert state.status == "confirmed"
    # A's reading changes in A's other browser; the first browser's stale move is refused, naming no state.
    workspace.save_reading(CASE, 0, "dr_a", "annotator_a", [BOX.translated(1, 0)])
    with pytest.raises(ConflictError) as refused:
        workspace.save_reading(CASE, 0, "dr_a", "annotator_a", [BOX.translated(2, 0)],
                               expected_reading=state.reading_a.checksum)
    assert "reading A of frame 0 changed since it was shown" in refused.value.reason
    assert "confirmed" not in str(refused.value) and "dr_b" not in str(refused.value)
    with pytest.raises(ConflictError):
        workspace.withdraw_reading(CASE, 0, "dr_a", "annotator_a", expected_reading=NO_READING)
    current = workspace.frame_state(CASE, 0).reading_a.checksum
    assert workspace.withdraw_reading(CASE, 0, "dr_a", "annotator_a", expected_reading=current).reading_a is None
