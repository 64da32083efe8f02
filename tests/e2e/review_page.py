"""Driving the review UI as a person would: by labels, keys and drags."""

from __future__ import annotations

from app.ui.pointer import CameraPose, image_to_screen
from tests.e2e.reviewers import SECRETS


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

    def dismiss_notifications(self) -> None:
        for close in self.page.locator(".mantine-Notification-closeButton").all():
            try:
                close.click(timeout=2000)
            except Exception:
                pass

    def drag_image(self, pose: CameraPose, start: tuple[float, float], end: tuple[float, float], steps: int = 12) -> None:
        """Drag on the canvas from image point ``start`` to image point ``end``."""
        # The pose is in drawing-buffer pixels; the mouse moves in CSS pixels.
        canvas = self.page.locator("canvas").first.bounding_box()
        scale_x, scale_y = canvas["width"] / pose.canvas_width, canvas["height"] / pose.canvas_height
        (x0, y0), (x1, y1) = image_to_screen(pose, *start), image_to_screen(pose, *end)
        x0, x1 = canvas["x"] + x0 * scale_x, canvas["x"] + x1 * scale_x
        y0, y1 = canvas["y"] + y0 * scale_y, canvas["y"] + y1 * scale_y
        mouse = self.page.mouse
        mouse.move(x0, y0)
        mouse.down()
        mouse.move(x1, y1, steps=steps)
        mouse.up()

    def focus_canvas(self) -> None:
        """Hotkeys fire while the canvas has focus (not while typing in a field)."""
        self.page.locator("canvas").first.focus()
