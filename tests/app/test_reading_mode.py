"""The reading mode's parts that need no browser (``app.ui.reading``), on a real store: which modes a
reviewer may pick, what a reader sees of a frame, the reader's queue, and saves that check the
reader's own side only."""

from __future__ import annotations

import pytest

from annotations.case_files import read_case_files
from annotations.readings import NO_READING
from annotations.roster import ADJUDICATOR, REVIEWER, Role
from annotations.store import Workspace
from app.ui import reading
from tests.app.labelled_case import BOX, FRAMES, write_case

CASE = "run1"


@pytest.fixture
def workspace(tmp_path):
    """run1 with annotator B's LabelMe files (tests.app.labelled_case) and none of A's: A reads in the browser."""
    case = write_case(tmp_path / "case")
    for path in case["a"].glob("*.json"):
        path.unlink()
    workspace = Workspace.open(tmp_path / "ws", create=True)
    workspace.add_reviewer("dr_a", [Role("annotator_a", CASE), Role(REVIEWER)])
    workspace.add_reviewer("dr_b", [Role("annotator_b", CASE)])
    workspace.add_reviewer("dr_c", [Role(ADJUDICATOR)])
    workspace.import_files(CASE, read_case_files(case["sequence"], case["a"], case["b"]))
    yield workspace
    workspace.close()


def test_the_modes_follow_the_roster_and_reading_is_the_default_for_a_reader(workspace):
    assert reading.mode_options(workspace.roles_on("dr_a", CASE)) == ["Review", "Reading as A"]
    assert reading.mode_options(workspace.roles_on("dr_c", CASE)) == ["Review"]
    assert reading.mode_options({"annotator_a", "annotator_b"}) == ["Review", "Reading as A", "Reading as B"]
    assert reading.default_mode(workspace.roles_on("dr_a", CASE), None) == "Reading as A"
    assert reading.default_mode(workspace.roles_on("dr_a", CASE), "Review") == "Review"  # remembered
    assert reading.default_mode(workspace.roles_on("dr_c", CASE), "Reading as A") == "Review"  # not theirs
    assert reading.default_mode(workspace.roles_on("dr_a", "another"), "Reading as A") == "Review"
    assert reading.side_of("Reading as B") == "annotator_b" and reading.side_of("Review") is None
    assert reading.side_of("Reading as C") is None


def test_a_reader_sees_their_own_side_and_queue_only(workspace):
    states = workspace.frame_states(CASE)
    # B's files: frames 0, 1, 3 a box, 4 "no tip"; A has read nothing.
    mine = [reading.own_reading(state, "annotator_a") for state in states]
    assert not any(own.read for own in mine) and {own.checksum for own in mine} == {NO_READING}
    theirs = [reading.own_reading(state, "annotator_b") for state in states]
    assert [own.read for own in theirs] == [True, True, False, True, True, False]
    assert theirs[4].box is None and theirs[4].describe() == "tip not visible (from the file annotator_b/frame_0004.json)"
    assert reading.timeline_statuses(states, "annotator_b") == ["read", "read", "unread", "read", "read_absent", "unread"]
    assert reading.unread_frames(states, "annotator_b") == [2, 5]
    assert reading.next_unread(states, "annotator_b", 2, +1) == 5
    assert reading.next_unread(states, "annotator_b", 5, +1) == 2  # round and round
    assert reading.next_unread(states, "annotator_b", 2, -1) == 5
    assert reading.next_unread(states, "annotator_b", 3, -1) == 2


def test_saves_check_the_readers_own_side_and_tell_nothing_of_the_other(workspace):
    seen = reading.own_reading(workspace.frame_state(CASE, 0), "annotator_a")
    outcome = reading.save(workspace, CASE, 0, "dr_a", "annotator_a", [BOX], seen=seen, verb="draw box")
    assert outcome.ok and outcome.state.status == "confirmed"  # B's file agrees with it
    assert outcome.message == "Saved: your reading A of frame 0 (draw box): [94.0, 94.0, 106.0, 106.0] (drawn here)"
    # The frame's revision moved (A's own save); a reader's next save checks their side, not the revision.
    seen = reading.own_reading(outcome.state, "annotator_a")
    moved = reading.save(workspace, CASE, 0, "dr_a", "annotator_a", [BOX.translated(1, 0)], seen=seen, verb="move box")
    assert moved.ok and moved.state.a == BOX.translated(1, 0)
    # What A saw of their own side is stale (moved in another browser meanwhile): a conflict, no save.
    stale = reading.save(workspace, CASE, 0, "dr_a", "annotator_a", [BOX.translated(9, 0)], seen=seen, verb="move box")
    assert stale.conflict and not stale.ok and "reading A of frame 0 changed" in stale.message
    assert "B" not in stale.message.replace("reading A", "")
    assert workspace.frame_state(CASE, 0).a == BOX.translated(1, 0)

    # Take back: the browser reading goes, a file reading (B's) cannot be taken back in the browser.
    seen = reading.own_reading(workspace.frame_state(CASE, 0), "annotator_a")
    back = reading.take_back(workspace, CASE, 0, "dr_a", "annotator_a", seen=seen)
    assert back.ok and back.state.reading_a is None and back.state.status == "single_b"
    seen = reading.own_reading(workspace.frame_state(CASE, 0), "annotator_b")
    refused = reading.take_back(workspace, CASE, 0, "dr_b", "annotator_b", seen=seen)
    assert not refused.ok and "is the file annotator_b/frame_0000.json" in refused.message
    # Someone who reads no side of the case is refused by the store.
    seen = reading.own_reading(workspace.frame_state(CASE, 2), "annotator_a")
    outsider = reading.save(workspace, CASE, 2, "dr_c", "annotator_a", [BOX], seen=seen, verb="draw box")
    assert not outsider.ok and "dr_c is not annotator A" in outsider.message
    assert workspace.frame_state(CASE, 2).reading_a is None
    assert len(workspace.frame_states(CASE)) == FRAMES
