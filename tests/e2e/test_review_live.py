"""Live updates: what anyone decides reaches every other reviewer on the case, and new cases appear.

As found: one reviewer still saw the old label 8 s after another had decided the frame, and a case
imported while the server ran appeared only after a reload.
"""

from __future__ import annotations

from annotations.store import Workspace
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of

LIVE_S = 10  # generous for a loaded machine; the watcher looks every 0.3 s


def test_a_decision_refreshes_the_frame_and_timeline_of_every_other_reviewer(review_app, new_page, workspace_dir):
    app = review_app
    workspace = app.workspace
    alice = ReviewPage(new_page(), app.url).open()
    bob = ReviewPage(new_page(), app.url).open()
    alice.sign_in("alice")
    bob.sign_in("bob")
    alice_session, bob_session = session_of(app, "alice"), session_of(app, "bob")
    case = alice_session.case
    undecided = [s.frame for s in workspace.frame_states(case) if s.decided_by is None]
    frame, other = undecided[0], undecided[1]
    alice_session.go_to(frame)
    bob_session.go_to(frame)

    alice.focus_canvas()
    alice.page.keyboard.press("v")
    alice.expect_text(f"Saved: tip not visible, frame {frame}")
    bob.expect_text(f"alice: tip not visible, frame {frame}", timeout=LIVE_S * 1000)
    border, text = bob_session.view._absent  # drawn on bob's frame
    assert border.visible and text.visible and text.text == "tip not visible (adjudicated, alice)"
    assert bob_session.state.action == "not_visible"
    assert bob_session.states[frame].status == "adjudicated" and bob_session._timeline_key[0][frame] == "adjudicated"

    # A frame bob does not look at: his timeline follows, no notice about his frame.
    alice_session.go_to(other)
    alice.page.keyboard.press("v")
    alice.expect_text(f"Saved: tip not visible, frame {other}")
    wait_until(lambda: bob_session.states[other].status == "adjudicated", timeout=LIVE_S, what="bob's timeline")
    assert bob_session.frame == frame

    # Another program deciding on the same workspace reaches both.
    with Workspace.open(workspace_dir) as elsewhere:
        elsewhere.undo(case, "alice")
    bob_session.go_to(other)
    wait_until(lambda: bob_session.state.decided_by is None and alice_session.states[other].decided_by is None,
               timeout=LIVE_S, what="the undo made elsewhere")


def test_a_case_imported_while_the_server_runs_appears_without_a_reload(review_app, new_page, workspace_dir):
    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("ines")
    session = session_of(app, "ines")
    first = app.workspace.case(session.case)
    with Workspace.open(workspace_dir) as elsewhere:
        elsewhere.import_case("zz_new_run", first.sequence_path, first.a_dir, first.b_dir,
                              annotator_a=first.annotator_a, annotator_b=first.annotator_b)
    ui.expect_text("New case in the workspace: zz_new_run", timeout=LIVE_S * 1000)
    assert "zz_new_run" in session.case_picker.options
    ui.page.get_by_label("Case").click()
    ui.page.get_by_role("option", name="zz_new_run").click()
    wait_until(lambda: session.case == "zz_new_run", what="the new case opened")
    ui.expect_text("case zz_new_run")
