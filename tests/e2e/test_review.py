"""A realistic review in the browser, checked against what the store holds."""

from __future__ import annotations

import json
import math
import zipfile

import pytest

from app.ui.camera_view import PANEL_FRACTION
from app.ui.pointer import fit_view, image_to_screen, is_straight
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage


def session_of(app, reviewer: str):
    return wait_until(
        lambda: next((s for s in list(app.sessions.values()) if s.reviewer == reviewer and s.state is not None), None),
        what=f"the session of {reviewer}",
    )


def fitted_pose(session):
    """The camera pose once the browser has taken the straight-on fitted view and stays there."""
    import time

    def ready():
        try:
            pose = session.view.pose()
        except AssertionError:
            return None
        expected = fit_view(session.info.width, session.info.height, pose.canvas_width, pose.canvas_height,
                            panel_fraction=PANEL_FRACTION)
        if is_straight(pose.wxyz) and abs(pose.position[0] - expected.position[0]) < 1e-3 \
                and abs(pose.position[2] - expected.position[2]) < 1e-3:
            return pose
        return None

    while True:
        pose = wait_until(ready, what="the fitted camera")
        time.sleep(0.5)  # the camera may still be settling after an orbit
        if ready() == pose:
            return pose


def decision_of(workspace, case, frame):
    return workspace.frame_state(case, frame)


def test_realistic_review(review_app, new_page, tmp_path):
    app = review_app
    workspace = app.workspace
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("alice")
    session = session_of(app, "alice")
    case = session.case

    # Step through the flagged frames, most severe first, to a disagreement: the consensus of two readers
    # apart is refused (the button is disabled, and its key says why); one reader's box is taken instead.
    queue = [state.frame for state in workspace.review_queue(case)]
    assert queue, "the demo case has flagged frames"
    target = None
    for expected in queue:
        ui.click("Next flagged")
        ui.expect_text(f"Flagged frame {expected} (")
        assert session.frame == expected
        if workspace.frame_state(case, expected).protocol_status == "disagreement":
            target = expected
            break
    assert target is not None, "a flagged frame where the readers disagree"
    assert ui.button("Accept consensus").is_disabled()
    ui.focus_canvas()
    ui.page.keyboard.press("c")
    ui.expect_text("Not saved: annotators A and B disagree: centres")
    assert workspace.frame_state(case, target).decided_by is None
    ui.click("Accept A")
    ui.expect_text(f"Saved: accept A, frame {target}")
    state = workspace.frame_state(case, target)
    assert (state.action, state.decided_by, state.source) == ("accept_a", "alice", "annotator_a")
    assert state.box == state.a
    entry = workspace.audit_log(case)[-1]
    assert (entry.who, entry.action, entry.frame, entry.after["action"]) == ("alice", "decide", target, "accept_a")

    # Draw a new box by dragging on the image, away from the boxes shown (a drag near one edits it);
    # the stored corners are the intended pixels.
    draw_frame = next(f for f in range(session.info.frames) if f != target)
    shown = workspace.frame_state(case, draw_frame)
    spots = [(48.0, 48.0), (200.0, 48.0), (48.0, 200.0), (200.0, 200.0)]
    cx, cy = max(spots, key=lambda spot: min((math.hypot(spot[0] - b.center[0], spot[1] - b.center[1])
                                               for b in (shown.a, shown.b, shown.consensus, shown.box) if b is not None),
                                              default=1e9))
    ui.page.keyboard.press("Escape")
    session.go_to(draw_frame)
    ui.expect_text(f"frame **{draw_frame}**".replace("**", ""))
    pose = fitted_pose(session)
    ui.dismiss_notifications()
    # A drag on the background beside the image would orbit the camera: it snaps back straight.
    left_edge, _ = image_to_screen(pose, 0, 0)
    assert left_edge / pose.canvas_width > 0.05  # background to the left of the image
    mouse = ui.page.mouse
    mouse.move(20, 300)
    mouse.down()
    mouse.move(50, 360, steps=10)
    mouse.up()
    pose = fitted_pose(session)
    intended = (cx - 16, cy - 12, cx + 16, cy + 12)
    ui.drag_image(pose, intended[:2], intended[2:])
    ui.expect_text(f"Saved: draw box, frame {draw_frame}")
    drawn = workspace.frame_state(case, draw_frame)
    assert drawn.action == "draw" and drawn.decided_by == "alice"
    # Exact up to float noise once the half-CSS-pixel pointer offset is taken off (it would be ~0.17 px here).
    assert drawn.box.as_list() == pytest.approx(list(intended), abs=0.1)

    # Resize it by dragging its bottom-right handle; the stored box follows.
    ui.drag_image(pose, (intended[2], intended[3]), (intended[2] + 8, intended[3] + 10))
    resized = wait_until(lambda: (lambda s: s if s.revision > drawn.revision else None)(
        workspace.frame_state(case, draw_frame)), what="the resized box")
    ui.expect_text(f"Saved: resize box, frame {draw_frame} [" + ", ".join(f"{v:.1f}" for v in resized.box.as_list()) + "]")
    assert resized.action == "resize"
    assert resized.box.as_list() == pytest.approx([drawn.box.x1, drawn.box.y1, intended[2] + 8, intended[3] + 10], abs=0.5)
    drawn = resized

    # A hotkey: "V" marks the tip not visible on the frame shown.
    ui.focus_canvas()
    ui.page.keyboard.press("v")
    ui.expect_text(f"Saved: tip not visible, frame {draw_frame}")
    hidden = workspace.frame_state(case, draw_frame)
    assert hidden.action == "not_visible" and hidden.visible is False

    # Undo takes the hotkey's decision back: the drawn box is in force again.
    ui.click("Undo")
    ui.expect_text(f"Saved: undo, frame {draw_frame}")
    back = workspace.frame_state(case, draw_frame)
    assert back.action == "resize" and back.box == drawn.box
    assert [e.action for e in workspace.audit_log(case)][-1] == "undo"

    # Propose: the tracker runs in the background and its proposals are stored and shown.
    assert all(s.proposal is None for s in workspace.frame_states(case))
    ui.page.get_by_role("tab", name="Tracker").click()
    ui.click("Propose")
    ui.expect_text(f"proposal(s) for {case}", timeout=180_000)
    proposed = [s for s in workspace.frame_states(case) if s.proposal is not None]
    assert proposed, "proposals are in the store"
    assert all(0.0 <= s.proposal.confidence <= 1.0 for s in proposed)
    wait_until(lambda: session.state.revision == workspace.frame_state(case, session.frame).revision,
               what="the shown frame refreshed with the proposals")

    # Window/level from the Display tab re-windows the frame shown.
    ui.page.get_by_role("tab", name="Display").click()
    ui.text_field("Window").fill("64")
    ui.text_field("Window").press("Enter")
    wait_until(lambda: session.window == 64, what="the new window")
    assert app.frames(case).is_ready(session.frame, 64, session.level)

    # Play steps through the run at its frame rate; pressing again pauses.
    start = session.frame
    ui.click("Play")
    wait_until(lambda: session.frame >= min(start + 2, session.info.frames - 1) and session.frame != start,
               what="playback to advance")
    ui.click("Pause")
    wait_until(lambda: not session.playing, what="playback to pause")

    # Export, and receive the zip.
    ui.page.get_by_role("tab", name="Export").click()
    try:
        with ui.page.expect_download(timeout=180_000) as download_info:
            ui.click("Export")
        download = download_info.value
    except Exception as exc:
        raise AssertionError(f"no download; the export panel says: {session.export.message.content!r}") from exc
    path = tmp_path / download.suggested_filename
    download.save_as(path)
    assert path.name.endswith(".zip")
    with zipfile.ZipFile(path) as archive:
        assert archive.testzip() is None
        names = archive.namelist()
        manifest_name = next(name for name in names if name.endswith("/manifest.json"))
        manifest = json.loads(archive.read(manifest_name))
    assert manifest
    ui.page.screenshot(path=str(tmp_path / "after-export.png"))


def test_two_reviewers_on_one_frame(review_app, new_page):
    """Bob sees Alice's decision on the frame he has open within a second, with who made it, and may
    then decide knowingly; the store's revision check still stops a decision made on a state not seen."""
    from app.ui import actions

    app = review_app
    workspace = app.workspace
    alice = ReviewPage(new_page(), app.url).open()
    bob = ReviewPage(new_page(), app.url).open()
    alice.sign_in("alice")
    bob.sign_in("bob")
    alice_session, bob_session = session_of(app, "alice"), session_of(app, "bob")
    case = alice_session.case
    frame = next(s.frame for s in workspace.frame_states(case) if s.a is not None and s.b is not None)
    alice_session.go_to(frame)
    bob_session.go_to(frame)
    seen_by_bob = bob_session.state.revision
    assert alice_session.state.revision == seen_by_bob

    alice.click("Accept A")
    alice.expect_text(f"Saved: accept A, frame {frame}")
    state = workspace.frame_state(case, frame)
    bob.expect_text(f"alice: accept A, frame {frame}", timeout=5_000)  # the notice
    wait_until(lambda: bob_session.state.revision == state.revision, timeout=5, what="bob's view of alice's decision")
    bob.expect_text("by alice")
    # A decision on the revision bob saw before is refused, not saved over alice's.
    stale = actions.decide(workspace, case, frame, "bob", "accept_b", expected_revision=seen_by_bob)
    assert stale.conflict and "changed since you saw it" in stale.message
    assert workspace.frame_state(case, frame).decided_by == "alice"
    bob.click("Accept B")
    bob.expect_text(f"Saved: accept B, frame {frame}")
    assert workspace.frame_state(case, frame).decided_by == "bob"


def test_stopping_the_server_drops_a_pending_statistics_refresh(review_app, new_page, capsys):
    """A decision schedules a statistics refresh; the server stopped before it runs must not let it
    reach the closed workspace."""
    import time

    from app.ui.stats_panel import REFRESH_DELAY_S

    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("carol")
    session = session_of(app, "carol")
    ui.click("Next flagged")
    ui.expect_text("Flagged frame")
    ui.click("Tip not visible")
    ui.expect_text("Saved: ")
    app.stop()
    assert session.stats._timer is None
    time.sleep(2 * REFRESH_DELAY_S)
    assert "statistics not refreshed" not in capsys.readouterr().out
