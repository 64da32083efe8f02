"""Review throughput: a stretch of proposals accepted at once (counted first, one undo), buttons that
cannot apply disabled, messages and flags that leave once stale, "not visible" drawn on the frame, a
clickable timeline and plots, the controls above the fold at 1366 x 768, Play with loop and speed.

As found: each of 34 proposals needed its own keystroke; buttons were never disabled; stale messages
and resolved flags stayed listed; nothing marked a "tip not visible" frame in the image; the timeline
and plots could not be clicked; Undo/Redo and the key help sat below the fold; Play did not loop and
had no speed; the confidence plot drew across frames without a proposal.
"""

from __future__ import annotations

import numpy as np

from app.ui.frame_view import ABSENT_COLOR
from tests.e2e.conftest import wait_until
from tests.e2e.review_page import ReviewPage, session_of
from tests.e2e.test_review_tracker import pick_tracker


def open_case(ui, session, case: str) -> None:
    ui.page.get_by_label("Case").click()
    ui.page.get_by_role("option", name=case, exact=True).click()
    wait_until(lambda: session.case == case, what=f"case {case}")


def test_a_played_stretch_is_accepted_with_one_confirmation_and_undone_with_one_undo(unread_app, new_page):
    app = unread_app
    workspace = app.workspace
    page = new_page()
    ui = ReviewPage(page, app.url).open()
    ui.sign_in("quinn")
    session = session_of(app, "quinn")
    case = "unread"
    open_case(ui, session, case)
    assert ui.button("Undo").is_disabled() and ui.button("Redo").is_disabled()  # nothing to take back yet
    page.get_by_role("tab", name="Tracker").click()
    pick_tracker(ui, "ncc")
    ui.click("Propose")
    ui.expect_text(f"proposal(s) for {case}", timeout=180_000)
    page.get_by_role("tab", name="Review").click()

    # Play through the run (space), then Shift+P counts and asks; a second Shift+P accepts them all.
    ui.focus_canvas()
    page.keyboard.press("End")
    wait_until(lambda: session.frame == session.info.frames - 1, what="the last frame")
    page.keyboard.press("Home")
    page.keyboard.press(" ")
    wait_until(lambda: len(session.stretch.seen) == session.info.frames and not session.playing, what="the run played through")
    from app.ui.actions import stretch_frames

    expected = stretch_frames(workspace.frame_states(case), 0, session.info.frames - 1)
    assert expected, "unflagged proposals to accept"
    ui.expect_text(f"{len(expected)} unflagged proposal(s) in frames 0-{session.info.frames - 1}")
    decisions = workspace.row_counts()["decisions"]
    page.keyboard.press("Shift+P")
    ui.expect_text(f"Accept the tracker's proposals on {len(expected)} frames")
    assert workspace.row_counts()["decisions"] == decisions  # counted and asked, nothing saved yet
    page.keyboard.press("Shift+P")
    ui.expect_text(f"Saved: accept proposal on {len(expected)} frames")
    states = {s.frame: s for s in workspace.frame_states(case)}
    assert all(states[f].action == "accept_proposal" and states[f].decided_by == "quinn" for f in expected)
    assert not ui.button("Undo").is_disabled()

    # One undo takes the whole stretch back, one redo brings it back.
    ui.click("Undo")
    ui.expect_text(f"Saved: undo of {len(expected)} decisions")
    assert all(workspace.frame_state(case, f).decided_by is None for f in expected)
    ui.click("Redo")
    ui.expect_text(f"Saved: redo of {len(expected)} decisions")
    assert all(workspace.frame_state(case, f).decided_by == "quinn" for f in expected)

    # A stretch typed in, and Escape cancelling one waiting for confirmation.
    ui.click("Undo")
    ui.expect_text(f"Saved: undo of {len(expected)} decisions")
    first, last = expected[0], expected[len(expected) // 2]
    for label, value in (("From frame", first), ("To frame", last)):
        ui.page.get_by_label(label).fill(str(value))
        ui.page.get_by_label(label).press("Enter")
    part = [f for f in expected if first <= f <= last]
    ui.expect_text(f"{len(part)} unflagged proposal(s) in frames {first}-{last}")
    ui.focus_canvas()
    page.keyboard.press("Shift+P")
    ui.expect_text(f"Accept the tracker's proposals on {len(part)} frames")
    page.keyboard.press("Escape")
    ui.expect_text("Stretch accept cancelled: nothing saved.")
    assert all(workspace.frame_state(case, f).decided_by is None for f in expected)


def test_disabled_buttons_stale_messages_not_visible_timeline_and_plots(review_app, new_page, tmp_path):
    app = review_app
    page = new_page()
    ui = ReviewPage(page, app.url).open()
    ui.sign_in("rosa")
    session = session_of(app, "rosa")
    assert ui.button("Accept proposal").is_disabled()  # no proposals in this case yet
    only_b = next((s for s in session.states if s.a is None and s.b is not None), None)
    if only_b is not None:
        ui.go_to_frame(only_b.frame)
        ui.expect_text(f"frame {only_b.frame} of")
        assert ui.button("Accept A").is_disabled() and not ui.button("Accept B").is_disabled()

    # A decision on a flagged frame: its flags leave the list; the message leaves with the frame.
    ui.focus_canvas()
    page.keyboard.press("n")
    ui.expect_text("Flagged frame")
    frame = session.frame
    page.keyboard.press("v")
    ui.expect_text(f"Saved: tip not visible, frame {frame}")
    ui.expect_text("open flags: none")
    # "Not visible" drawn on the frame: the red border around the image.
    page.wait_for_timeout(1500)
    page.screenshot(path=str(tmp_path / "absent.png"))
    shot = np.asarray(__import__("cv2").cvtColor(__import__("cv2").imread(str(tmp_path / "absent.png")), 4))
    red = (np.abs(shot.astype(int) - np.array(ABSENT_COLOR)).sum(axis=2) < 60).sum()
    assert red > 500, f"{red} red pixels: no border drawn"
    page.keyboard.press("ArrowRight" if frame < session.info.frames - 1 else "ArrowLeft")
    wait_until(lambda: session.frame != frame, what="the step")
    wait_until(lambda: session.status_line.content == "", what="the message about the frame left to leave")

    # The timeline is the frame slider's track: a click on it goes to the frame under the pointer.
    track = page.locator(f'[id="{session.slider._impl.uuid}"] .mantine-Slider-track')
    last = session.info.frames - 1
    before = session.frame
    target = round(last * 0.75) if abs(round(last * 0.75) - before) > 2 else round(last * 0.4)
    for _ in range(3):  # a click while the panel re-renders can be lost: measured and clicked again
        box = track.bounding_box()
        page.mouse.click(box["x"] + box["width"] * target / last, box["y"] + box["height"] / 2)
        try:
            wait_until(lambda: session.frame != before, timeout=10, what=f"frame {target} from the timeline")
            break
        except AssertionError:
            continue
    page.wait_for_timeout(300)
    # within a frame: the slider maps the pointer over its whole width, a few pixels wider than the track
    assert abs(session.frame - target) <= 1, (session.frame, target)

    # A click on a plot of the Statistics tab shows the frame under it.
    page.get_by_role("tab", name="Statistics").click()
    plot = page.locator(".u-over").first
    plot.wait_for()
    over = plot.bounding_box()
    page.mouse.click(over["x"] + over["width"] * 0.25, over["y"] + over["height"] / 2)
    wait_until(lambda: session.frame == round(last * 0.25), what="the frame from the plot")
    confidence = session.stats.agreement_plot.series[2]
    assert confidence["width"] == 0 and confidence["points"]["show"]  # dots: no line across frames without one


def test_controls_above_the_fold_at_1366_by_768_and_play_with_loop_and_speed(review_app, browser):
    app = review_app
    context = browser.new_context(viewport={"width": 1366, "height": 768})
    try:
        page = context.new_page()
        ui = ReviewPage(page, app.url).open()
        ui.sign_in("sam")
        session = session_of(app, "sam")
        for label in ("Undo", "Redo", "Accept A", "Tip not visible"):
            box = ui.button(label).bounding_box()
            assert box["y"] + box["height"] <= 768, f"{label} below the fold"
        help_text = page.get_by_text("Keys:", exact=False).first.bounding_box()
        assert help_text["y"] + help_text["height"] <= 768, "the key help below the fold"

        page.get_by_role("tab", name="Display").click()
        page.get_by_label("Loop").check()
        page.get_by_label("Play speed").click()
        page.get_by_role("option", name="4x", exact=True).click()
        wait_until(lambda: session.playback.loop.value and session.playback.speed.value == "4x", what="the settings")
        session.go_to(session.info.frames - 3)
        ui.click("Play")
        wait_until(lambda: session.frame == session.info.frames - 1, what="the last frame")
        wait_until(lambda: session.frame < 3, what="the loop back to the start")
        assert session.playing
        ui.click("Pause")
        wait_until(lambda: not session.playing, what="the pause")
    finally:
        context.close()
