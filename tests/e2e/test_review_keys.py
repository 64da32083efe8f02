"""The review keys work wherever focus is, and the flagged walk goes round in severity order.

As found: once a tab had been clicked (Display, for window/level) the arrows switched tabs instead
of frames; with a slider focused an arrow moved the slider and the frame (two steps); the left
arrow also moved the camera; Next flagged stopped at the end ("No more flagged frames in that
direction" with 3 left) and the most severe frame was reachable only with Previous flagged.
"""

from __future__ import annotations

import time

from app.ui.actions import review_queue
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of

SETTLE_S = 1.5  # long enough for a second (unwanted) step to reach the server


def camera_of(session) -> tuple:
    camera = session.client.camera
    return tuple(round(float(v), 3) for v in (*camera.position, *camera.look_at))


def test_arrows_home_end_and_decision_keys_wherever_focus_is(review_app, new_page):
    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("kim")
    session = session_of(app, "kim")
    last = session.info.frames - 1
    camera = camera_of(session)

    # A clicked tab keeps its place: the arrow steps the frame.
    display = ui.page.get_by_role("tab", name="Display")
    display.click()
    ui.page.keyboard.press("ArrowRight")
    wait_until(lambda: session.frame == 1, what="one step on")
    assert display.get_attribute("aria-selected") == "true"

    # A focused slider takes no arrow of its own: one frame step, not two, and the window stays.
    ui.page.locator(f'[id="{session.display.window_slider._impl.uuid}"] [role=slider]').focus()
    ui.page.keyboard.press("ArrowRight")
    wait_until(lambda: session.frame == 2, what="the second step")
    ui.page.locator(f'[id="{session.slider._impl.uuid}"] [role=slider]').focus()
    ui.page.keyboard.press("ArrowRight")
    wait_until(lambda: session.frame == 3, what="the third step")
    time.sleep(SETTLE_S)
    assert session.frame == 3 and session.window == 255

    # Home and End; the left arrow steps back and moves no camera.
    ui.page.keyboard.press("End")
    wait_until(lambda: session.frame == last, what="the last frame")
    ui.page.keyboard.press("Home")
    wait_until(lambda: session.frame == 0, what="the first frame")
    ui.page.keyboard.press("ArrowRight")
    ui.page.keyboard.press("ArrowRight")
    ui.page.keyboard.press("ArrowLeft")
    wait_until(lambda: session.frame == 1, what="back one")
    for key in ("ArrowLeft", "ArrowUp", "ArrowDown", "w", "d", "q"):  # viser's camera keys
        ui.page.keyboard.down(key)
        time.sleep(0.3)
        ui.page.keyboard.up(key)
    time.sleep(SETTLE_S)
    assert camera_of(session) == camera

    # A decision key after a click on a button.
    ui.page.get_by_role("tab", name="Review").click()
    ui.click("Next flagged")
    flagged = session.frame
    ui.page.keyboard.press("v")
    ui.expect_text(f"Saved: tip not visible, frame {flagged}")
    assert app.workspace.frame_state(session.case, flagged).action == "not_visible"

    # Typing in a text field keeps every key.
    field = ui.text_field("Reason")
    field.click()
    field.press_sequentially("b ok")
    ui.page.keyboard.press("ArrowLeft")
    time.sleep(SETTLE_S)
    assert field.input_value() == "b ok"
    assert session.frame == flagged and app.workspace.frame_state(session.case, flagged).action == "not_visible"


def test_the_flagged_walk_wraps_around_in_severity_order_both_ways(review_app, new_page):
    app = review_app
    ui = ReviewPage(new_page(), app.url).open()
    ui.sign_in("lee")
    session = session_of(app, "lee")
    case = session.case
    queue = [state.frame for state in app.workspace.review_queue(case)]
    assert len(queue) >= 3
    assert queue == review_queue(session.states)
    ui.expect_text(f"{len(queue)} flagged left")
    ui.focus_canvas()

    def press(key: str, expected: int, position: int) -> None:
        ui.page.keyboard.press(key)
        ui.expect_text(f"Flagged frame {expected} (")
        ui.expect_text(f"{position} of {len(queue)} flagged")
        assert session.frame == expected

    for position, frame in enumerate(queue, start=1):
        press("n", frame, position)
    press("n", queue[0], 1)  # past the least severe: round to the most severe
    press("Shift+N", queue[-1], len(queue))  # and back round the other way
    press("Shift+N", queue[-2], len(queue) - 1)

    # Deciding a frame takes it off the walk and off the count; the next one moves into its place.
    ui.page.keyboard.press("v")
    ui.expect_text(f"Saved: tip not visible, frame {queue[-2]}")
    ui.expect_text(f"{len(queue) - 1} flagged left")
    left = [state.frame for state in app.workspace.review_queue(case)]
    assert len(left) == len(queue) - 1
    ui.page.keyboard.press("n")
    ui.expect_text(f"Flagged frame {queue[-1]} (")
    ui.expect_text(f"{len(left)} of {len(left)} flagged")
