"""A steady view, and handles that a hand can hit.

As found: zoom with the wheel, click the image (any draw does), press the right arrow: the view
snapped back to fit, every time; a reload lost it too. A near miss of a 6-screen-px handle drew
a new 3.6 x 2.3 px box that replaced the label, and the status said "draw box" for moves and
resizes alike.
"""

from __future__ import annotations

import pytest

from annotations.boxes import Box
from app.ui.frame_view import HANDLE_SCREEN, MIN_BOX_SIDE_PX
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of, settled_pose


def position(pose) -> tuple:
    return tuple(round(v, 2) for v in pose.position)


def zoom_in(ui, session, at: tuple[float, float], clicks: int = 4) -> None:
    pose = settled_pose(session)
    x, y = ui.to_page(pose, at)
    ui.page.mouse.move(x, y)
    for _ in range(clicks):
        ui.page.mouse.wheel(0, -240)
    wait_until(lambda: session.view.camera.view is not None and not session.view.camera.fitted
               and session.view.camera.view.distance < 0.7 * abs(pose.position[2]), what="the zoom to arrive")


def test_zoom_and_pan_survive_steps_decisions_draws_and_a_reload(review_app, new_page):
    app = review_app
    workspace = app.workspace
    page = new_page()
    ui = ReviewPage(page, app.url).open()
    ui.sign_in("mia")
    session = session_of(app, "mia")
    case = session.case
    session.go_to(3)
    tip = next(s for s in session.states if s.box is not None or s.a is not None)
    centre = (tip.box or tip.a).center
    zoom_in(ui, session, centre)
    # Pan with the right button (the camera's own gesture): still straight, moved.
    zoomed = settled_pose(session)
    x, y = ui.to_page(zoomed, centre)
    page.mouse.move(x, y)
    page.mouse.down(button="right")
    page.mouse.move(x + 40, y + 25, steps=6)
    page.mouse.up(button="right")
    wait_until(lambda: position(session.view.pose()) != position(zoomed), what="the pan")
    view = settled_pose(session)

    # A click on the image, a frame step, a decision, a draw: the view stays as the reviewer left it.
    x, y = ui.to_page(view, centre)
    page.mouse.click(x, y)
    page.keyboard.press("ArrowRight")
    wait_until(lambda: session.frame == 4, what="the step")
    page.keyboard.press("v")
    ui.expect_text("Saved: tip not visible, frame 4")
    page.keyboard.press("ArrowRight")
    wait_until(lambda: session.frame == 5, what="the second step")
    shown = workspace.frame_state(case, 5)
    spot = max(((60.0, 60.0), (200.0, 200.0)), key=lambda p: min(
        [abs(p[0] - b.center[0]) + abs(p[1] - b.center[1]) for b in (shown.a, shown.b, shown.consensus, shown.box)
         if b is not None] or [1e9]))
    ui.drag_image(view, spot, (spot[0] + 10, spot[1] + 9))
    ui.expect_text("Saved: draw box, frame 5")
    assert position(settled_pose(session)) == position(view)

    # An orbit (a drag on the background) comes back to the reviewer's view, not to the fitted one.
    page.mouse.move(15, 400)
    page.mouse.down()
    page.mouse.move(60, 460, steps=8)
    page.mouse.up()
    assert position(settled_pose(session)) == position(view)

    # A reload comes back to the same case, frame and view (kept in the browser, per reviewer).
    page.wait_for_timeout(1000)  # the place is written a moment after it changes
    ui.reload()  # signed in again with the key the browser keeps
    session = session_of(app, "mia")
    assert (session.case, session.frame) == (case, 5)
    assert position(settled_pose(session)) == position(view)


def test_handles_keep_their_screen_size_and_a_missed_handle_never_replaces_the_label(review_app, new_page):
    app = review_app
    workspace = app.workspace
    page = new_page()
    ui = ReviewPage(page, app.url).open()
    ui.sign_in("noor")
    session = session_of(app, "noor")
    case = session.case
    frame = next(s.frame for s in session.states if s.a is None and s.b is None) if any(
        s.a is None and s.b is None for s in session.states) else 0
    session.go_to(frame)
    label = Box(100.0, 100.0, 112.0, 112.0)
    workspace.decide(case, frame, "noor", "draw", box=label)
    session.go_to(frame)  # shows the label with its handles

    def handle_share() -> float:
        return session.view._handle_side / session.view._screen_scale()

    fitted = settled_pose(session)
    assert handle_share() == pytest.approx(HANDLE_SCREEN, rel=0.06)
    zoom_in(ui, session, label.center, clicks=6)
    pose = settled_pose(session)
    wait_until(lambda: handle_share() == pytest.approx(HANDLE_SCREEN, rel=0.06), what="the handles resized")
    # zoom_in's own bar: a loaded browser may merge the wheel events into fewer zoom steps
    assert abs(pose.position[2]) < 0.7 * abs(fitted.position[2])

    # A near miss of the bottom-right handle (a few screen px off it) still resizes the box.
    handle_px = ui.to_page(pose, (label.x2, label.y2))
    per_image_px = ui.to_page(pose, (label.x2 + 1, label.y2))[0] - handle_px[0]
    miss = 10 / per_image_px  # 10 CSS px beside the handle's centre, in image px
    ui.drag_image(pose, (label.x2 + miss, label.y2 + miss), (label.x2 + miss + 4, label.y2 + miss + 3))
    ui.expect_text(f"Saved: resize box, frame {frame}")
    resized = workspace.frame_state(case, frame)
    assert resized.action == "resize"
    assert resized.box.as_list()[:2] == pytest.approx([label.x1, label.y1])
    assert resized.box.width == pytest.approx(label.width + 4, abs=0.5)

    # A press that hardly moves (a click) draws nothing; a box under the minimum side is refused.
    before = workspace.row_counts()["decisions"]
    far = (label.x1 - 60 / per_image_px, label.y1 - 60 / per_image_px)  # 60 CSS px off the box, in view
    x, y = ui.to_page(pose, far)
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 4, y + 2, steps=3)
    page.mouse.up()
    ui.drag_image(pose, far, (far[0] + MIN_BOX_SIDE_PX - 1.5, far[1] + 9))
    ui.expect_text("Not drawn: the box would be")
    ui.expect_text("The label is unchanged.")
    assert workspace.row_counts()["decisions"] == before
    assert workspace.frame_state(case, frame).box == resized.box

    # A drag inside the box moves it, named as a move in the status and the record.
    inside = resized.box.center
    ui.drag_image(pose, (inside[0] + 2, inside[1] + 2), (inside[0] + 8, inside[1] - 3))
    ui.expect_text(f"Saved: move box, frame {frame}")
    moved = workspace.frame_state(case, frame)
    assert moved.action == "move" and moved.box.width == pytest.approx(resized.box.width)
    assert moved.box.center[0] == pytest.approx(resized.box.center[0] + 6, abs=0.5)
    assert workspace.audit_log(case)[-1].after["action"] == "move"

    # A nudge of the box by 5 CSS px (under a click's travel on empty image) moves it too.
    nudged, step = moved.box.center, 5 / per_image_px
    ui.drag_image(pose, nudged, (nudged[0] + step, nudged[1]))
    nudge = wait_until(lambda: (state := workspace.frame_state(case, frame)).box != moved.box and state, what="the nudge")
    assert nudge.action == "move" and nudge.box.center[0] == pytest.approx(nudged[0] + step, abs=0.5)
