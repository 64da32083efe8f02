"""Driving the review UI as a person would: by labels, keys and drags."""

from __future__ import annotations

from app.ui.pointer import CameraPose, image_to_screen
from tests.e2e.conftest import wait_until
from tests.e2e.reviewers import SECRETS


def session_of(app, reviewer: str):
    """The server's session of ``reviewer`` once it shows a frame."""
    return wait_until(
        lambda: next((s for s in list(app.sessions.values()) if s.reviewer == reviewer and s.state is not None), None),
        what=f"the session of {reviewer}",
    )


class ReviewPage:
    def __init__(self, page, url: str):
        self.page = page
        self.url = url

    def open(self) -> "ReviewPage":
        self.page.goto(self.url)
        return self

    def button(self, label: str):
        return self.page.get_by_role("button", name=label, exact=True)

    def click(self, label: str) -> None:
        self.button(label).click()

    def text_field(self, label: str):
        # viser's text fields are labelled by a <label> in a sibling cell, not by aria.
        row = self.page.locator("div.mantine-Flex-root", has=self.page.locator(f"label:text-is('{label}')"))
        return row.locator("input:not([type=hidden]), textarea").first

    def mode_field(self):
        """The Mode dropdown: Review, or Reading as A / B for an annotator of the case."""
        return self.page.get_by_role("combobox", name="Mode", exact=True)

    def pick_mode(self, mode: str) -> None:
        self.mode_field().click()
        self.page.get_by_role("option", name=mode, exact=True).click()

    def go_to_frame(self, frame: int) -> None:
        """Type the frame number into the box beside the frame slider."""
        field = self.text_field("Frame")
        field.fill(str(frame))
        field.press("Enter")

    def expect_text(self, text: str, timeout: float = 60_000) -> None:
        self.page.get_by_text(text, exact=False).first.wait_for(timeout=timeout)

    def sign_in(self, reviewer: str, secret: str | None = None) -> None:
        """Type the reviewer's personal key (a test reviewer's, unless given) and sign in."""
        self.button("Sign in").wait_for()
        self.text_field("Personal key").fill(secret or SECRETS[reviewer])
        self.click("Sign in")
        self.button("Accept A").wait_for()

    def reload(self) -> None:
        """Reload the page; the browser signs in again with the key it keeps."""
        self.page.reload()
        self.button("Accept A").wait_for()

    def dismiss_notifications(self) -> None:
        for close in self.page.locator(".mantine-Notification-closeButton").all():
            try:
                close.click(timeout=2000)
            except Exception:
                pass

    def to_page(self, pose: CameraPose, point: tuple[float, float]) -> tuple[float, float]:
        """Page (CSS px) position where image point ``point`` is drawn."""
        # The pose is in drawing-buffer pixels; the mouse moves in CSS pixels.
        canvas = self.page.locator("canvas").first.bounding_box()
        x, y = image_to_screen(pose, *point)
        return canvas["x"] + x * canvas["width"] / pose.canvas_width, canvas["y"] + y * canvas["height"] / pose.canvas_height

    def drag_image(self, pose: CameraPose, start: tuple[float, float], end: tuple[float, float], steps: int = 12) -> None:
        """Drag on the canvas from image point ``start`` to image point ``end``."""
        (x0, y0), (x1, y1) = self.to_page(pose, start), self.to_page(pose, end)
        mouse = self.page.mouse
        mouse.move(x0, y0)
        mouse.down()
        mouse.move(x1, y1, steps=steps)
        mouse.up()

    def focus_canvas(self) -> None:
        """Leave any field, as a click beside the controls does: the review keys go to the review again."""
        self.page.evaluate("document.activeElement && document.activeElement.blur && document.activeElement.blur()")


def settled_pose(session, timeout: float = 60.0) -> CameraPose:
    """The camera pose once it is straight on and has stopped moving (the same twice, half a second apart)."""
    import time

    from app.ui.pointer import is_straight

    deadline = time.monotonic() + timeout
    last = None
    while True:
        try:
            pose = session.view.pose()
        except AssertionError:  # no camera message yet
            pose = None
        if pose is not None and pose == last and is_straight(pose.wxyz):
            return pose
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting for the camera to settle")
        last = pose
        time.sleep(0.5)
