"""Reading in the browser: annotators A and B of a case enter their own readings in the review UI, and
the protocol reconciles them as it does LabelMe files (two agreeing readers confirm a frame).

As found: everything done in the browser was a reviewer's adjudication, so a team without LabelMe
could not double-read at all; here each reader reads blind to the other, a reviewer sees the
result live, and a reviewer who reads no side of the case cannot enter a reading.
"""

from __future__ import annotations

import pytest

from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.reconciled import TRUSTED_STATES
from annotations.roster import REVIEWER, Role
from annotations.store import Workspace
from app.ui.reading import REVIEW
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of, settled_pose

CASE = "blank_run"  # sorts before the demo's cases: the first case a browser opens
LIVE_S = 10


@pytest.fixture
def reading_app(workspace_dir, tmp_path):
    """The demo workspace plus case ``blank_run``: the first demo run with two empty annotator folders, and
    its readers ann_a (annotator A, also a reviewer) and ann_b (annotator B) on the roster. Returns the
    app, the readers' keys and the demo's own reading A per frame (where the tip is)."""
    from app.ui.server import ReviewApp

    with Workspace.open(workspace_dir) as workspace:
        first = workspace.cases()[0]
        tips = [s.a or s.b for s in workspace.frame_states(first.name)]
        folders = [tmp_path / "blank_a", tmp_path / "blank_b"]
        for folder in folders:
            folder.mkdir()
        workspace.import_case(CASE, first.sequence_path, *folders, annotator_a="ann_a", annotator_b="ann_b")
        _, key_a = workspace.add_reviewer("ann_a", [Role("annotator_a", CASE), Role(REVIEWER)])
        _, key_b = workspace.add_reviewer("ann_b", [Role("annotator_b", CASE)])
    app = ReviewApp(workspace_dir, host="127.0.0.1", port=0)
    yield app, {"ann_a": key_a, "ann_b": key_b}, tips
    app.stop()


def box_text(box: Box) -> str:
    return "[" + ", ".join(f"{v:.1f}" for v in box.as_list()) + "]"


def read_box(page: ReviewPage, session, frame: int, box: Box, letter: str) -> None:
    """Go to ``frame`` and draw ``box`` on it, as the reader does; wait for the store's answer."""
    session.go_to(frame)
    page.drag_image(settled_pose(session), (box.x1, box.y1), (box.x2, box.y2))
    page.expect_text(f"Saved: your reading {letter} of frame {frame} (draw box)")


def test_two_annotators_read_blind_in_the_browser_and_their_agreement_confirms_frames(reading_app, new_page):
    app, keys, tips = reading_app
    workspace = app.workspace
    tipped = [frame for frame, tip in enumerate(tips) if tip is not None]
    agree, disagree, absent, taken_back, alone = tipped[0], tipped[1], tipped[2], tipped[3], tipped[4]
    away = Box(tips[disagree].x1, tips[disagree].y1, tips[disagree].x2, tips[disagree].y2)
    away = away.translated(40 if away.center[0] < 128 else -40, 0)  # B on the shaft, 40 px from A's tip

    # Alice (reviewer and adjudicator, no annotator of the case) watches the case in Review mode.
    alice_page = ReviewPage(new_page(), app.url).open()
    alice_page.sign_in("alice")
    alice = session_of(app, "alice")
    assert (alice.case, alice.reading) == (CASE, None)
    mode = alice_page.mode_field()
    assert mode.is_disabled() and mode.input_value() == REVIEW  # nothing to read here for her
    alice.go_to(disagree)

    # Annotator A signs in: the case opens in reading mode, named as such, blind by default.
    a_page = ReviewPage(new_page(), app.url).open()
    a_page.sign_in("ann_a", keys["ann_a"])
    a = session_of(app, "ann_a")
    assert (a.case, a.reading) == (CASE, "annotator_a")
    assert a_page.mode_field().input_value() == "Reading as A"
    a_page.expect_text("Reading as A: what you draw, move or resize")
    assert a_page.button("Accept A").is_disabled() and a_page.button("Confirm").is_disabled()
    assert not a_page.button("Tip not visible").is_disabled()

    for frame in (agree, disagree):
        read_box(a_page, a, frame, tips[frame], "A")
    # Alice, on the frame A just read, is told who read it (not what) and sees it arrive.
    alice_page.expect_text(f"ann_a: reading A, frame {disagree}", timeout=LIVE_S * 1000)
    wait_until(lambda: alice.state.status == "single_a", timeout=LIVE_S, what="alice's frame to follow")
    for frame in (taken_back, alone):
        read_box(a_page, a, frame, tips[frame], "A")
    a.go_to(absent)
    a_page.focus_canvas()
    a_page.page.keyboard.press("v")
    a_page.expect_text(f"Saved: your reading A of frame {absent} (tip not visible)")

    # A takes back one reading: that side is unread there again, and N finds it as the next to read.
    a.go_to(taken_back)
    a_page.focus_canvas()
    a_page.page.keyboard.press("z")
    a_page.expect_text(f"Taken back: your reading A of frame {taken_back}")
    assert workspace.frame_state(CASE, taken_back).reading_a is None
    read = {agree, disagree, absent, alone}
    a.go_to(agree)
    a_page.focus_canvas()
    a_page.page.keyboard.press("n")
    following = next(frame for frame in range(agree + 1, len(tips)) if frame not in read)
    wait_until(lambda: a.frame == following, what="N to the next frame A has not read")
    a_page.expect_text(f"Frame {following}: not read yet")

    state = workspace.frame_state(CASE, agree)
    assert (state.status, state.reading_a.reader, state.reading_a.origin) == ("single_a", "ann_a", "browser")
    assert state.status not in TRUSTED_STATES  # a lone reading is not a label

    # Annotator B reads the same frames and sees nothing of A's readings.
    b_page = ReviewPage(new_page(), app.url).open()
    b_page.sign_in("ann_b", keys["ann_b"])
    b = session_of(app, "ann_b")
    assert (b.case, b.reading) == (CASE, "annotator_b")
    b.go_to(agree)
    b_page.expect_text("Your reading B: not read yet")
    shown = b_page.page.content()
    assert box_text(workspace.frame_state(CASE, agree).a) not in shown and "single_a" not in shown
    assert "a" not in b.view._outlines or not b.view._outlines["a"].visible  # A's box is not in B's scene
    assert all(not node.visible for kind, node in b.view._outlines.items() if kind != "b")
    assert "not read yet" in b.display.status_legend.content  # the timeline's legend is the reader's

    read_box(b_page, b, agree, tips[agree].translated(0.5, 0.0), "B")
    read_box(b_page, b, disagree, away, "B")
    b.go_to(absent)
    b_page.focus_canvas()
    b_page.page.keyboard.press("v")
    b_page.expect_text(f"Saved: your reading B of frame {absent} (tip not visible)")
    assert "frame changed" not in b_page.page.content().lower()  # B's saves met none of A's work

    # Two agreeing readers confirm; a disagreement is flagged for an adjudicator; A alone stays untrusted.
    states = workspace.frame_states(CASE)
    assert states[agree].status == "confirmed" and states[agree].box is not None
    assert states[absent].status == "confirmed_absent"
    assert states[disagree].status == "disagreement" and "disagreement" in states[disagree].flags
    assert states[alone].status == "single_a" and states[alone].status not in TRUSTED_STATES
    assert (states[disagree].reading_b.reader, states[disagree].reading_b.origin) == ("ann_b", "browser")
    alice_page.expect_text(f"ann_b: reading B, frame {disagree}", timeout=LIVE_S * 1000)
    wait_until(lambda: alice.state.status == "disagreement", timeout=LIVE_S, what="alice's frame to follow")
    alice_page.expect_text("Status: disagreement")
    alice_page.expect_text("Readings: A ann_a, in the browser | B ann_b, in the browser")
    assert alice.states[agree].status == "confirmed"  # her timeline followed

    # In Review mode, A may not confirm the frame only A read: the protocol's refusal stands.
    a_page.pick_mode(REVIEW)
    wait_until(lambda: a.reading is None, what="A in Review mode")
    a.go_to(alone)
    a_page.expect_text("Readings: A ann_a, in the browser | B none")
    assert a_page.button("Confirm").is_disabled()
    a_page.focus_canvas()
    a_page.page.keyboard.press("k")
    a_page.expect_text("made this reading and cannot confirm it")
    assert workspace.frame_state(CASE, alone).decided_by is None


def test_a_reviewer_who_reads_no_side_of_the_case_cannot_enter_a_reading(reading_app, new_page):
    app, _keys, tips = reading_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("bob")
    bob = session_of(app, "bob")
    assert bob.case == CASE
    assert ui.mode_field().is_disabled()
    bob.set_mode("Reading as A")  # as a browser sending the mode anyway would
    ui.expect_text("Not allowed: bob reads no side of case blank_run")
    assert bob.reading is None and ui.mode_field().input_value() == REVIEW
    frame = next(frame for frame, tip in enumerate(tips) if tip is not None)
    with pytest.raises(BadInputError, match="bob is not annotator A"):
        app.workspace.save_reading(CASE, frame, "bob", "annotator_a", [tips[frame]])
    assert app.workspace.frame_state(CASE, frame).reading_a is None
