"""The Review tab: the decision buttons, undo and redo, the key help, the flagged walk, the stretch
accept and the inset. Buttons that cannot apply to the frame shown are disabled, their hint
saying why (the store's own refusal, ``Workspace.refusals``). While the reviewer reads as
annotator A or B (``app.ui.reading``) a banner says so and the buttons say what they do there."""

from __future__ import annotations

import numpy as np

from app.ui import actions
from app.ui.inset import render_inset
from app.ui.plain_text import html_lines

READING_HELP = ("<b>Reading as {letter}</b>: what you draw, move or resize, and V (tip not visible), is your own "
                "reading {letter} of the frame, not a decision. Z takes back your reading of this frame; N / Shift+N "
                "go to the next / previous frame you have not read. You see your reading only: the other reader's, "
                "the consensus, the label, the proposal and the statistics are hidden until you switch Mode to "
                "Review. Two agreeing readings confirm a frame; a reading alone is not trusted.")


def update(handle, **props) -> None:
    """Set the props that changed (each set is a message to the browser)."""
    for name, value in props.items():
        if getattr(handle, name) != value:
            setattr(handle, name, value)


class ReviewPanel:
    def __init__(self, session, gui):
        self.session = session
        self.buttons = {}
        self._hints = {}
        for spec in actions.DECISION_BUTTONS:
            hint = f"{spec.description} (key {spec.hotkey})"
            self._hints[spec.action] = hint
            button = gui.add_button(spec.label, hint=hint)
            button.on_click(lambda _event, action=spec.action: session.decide(action))
            self.buttons[spec.action] = button
        self.reason = gui.add_text("Reason", initial_value="", hint="why you decided so (stored with the decision)")
        self.undo_button = gui.add_button(actions.UNDO.label, hint="key Z", disabled=True)
        self.redo_button = gui.add_button(actions.REDO.label, hint="key Y", disabled=True)
        self.undo_button.on_click(lambda _event: session.take_back("undo"))
        self.redo_button.on_click(lambda _event: session.take_back("redo"))
        gui.add_markdown(actions.KEY_HELP)
        # Below the buttons, so that they stay where they are in either mode.
        self.reading_banner = gui.add_html("", visible=False)
        self.next_button = gui.add_button(actions.NEXT_FLAGGED.label, hint="key N")
        self.previous_button = gui.add_button(actions.PREVIOUS_FLAGGED.label, hint="shift+N")
        self.next_button.on_click(lambda _event: session.step_flagged(+1))
        self.previous_button.on_click(lambda _event: session.step_flagged(-1))
        with gui.add_folder("Accept a stretch"):
            self.stretch_text = gui.add_markdown("")
            self.stretch_from = gui.add_number("From frame", initial_value=0, min=0, step=1)
            self.stretch_to = gui.add_number("To frame", initial_value=0, min=0, step=1)
            self.stretch_button = gui.add_button(actions.ACCEPT_STRETCH.label, disabled=True,
                                                 hint="asks first, with the count (shift+P; Escape cancels)")
        self.stretch_button.on_click(lambda _event: session.stretch.press())
        for field in (self.stretch_from, self.stretch_to):
            field.on_update(self._stretch_edited)
        self.inset = gui.add_image(render_inset(np.zeros((64, 64), dtype=np.uint8), {}, None), label=None,
                                   format="jpeg")

    def _stretch_edited(self, event) -> None:
        if event.client is not None:  # the reviewer typed it (not the session following the frames seen)
            self.session.stretch.edited()

    def show_refusals(self, refusals: dict[str, str]) -> None:
        for action, button in self.buttons.items():
            reason = refusals.get(action)
            update(button, disabled=reason is not None,
                   hint=self._hints[action] if reason is None else f"Not here: {reason}")

    def show_history(self, undo_frames: tuple[int, ...], redo_frames: tuple[int, ...]) -> None:
        for button, frames, name, key in ((self.undo_button, undo_frames, "take back", "Z"),
                                          (self.redo_button, redo_frames, "bring back", "Y")):
            if not frames:
                update(button, disabled=True, hint=f"nothing to {name} in this case (key {key})")
            else:
                what = f"frame {frames[0]}" if len(frames) == 1 else f"{len(frames)} frames ({actions.frame_span(frames)})"
                update(button, disabled=False, hint=f"{name} your decision on {what} (key {key})")

    def show_mode(self, side: str | None) -> None:
        """The banner that names the reading mode (hidden in Review mode)."""
        if side is None:
            update(self.reading_banner, visible=False)
        else:
            update(self.reading_banner, content=html_lines(READING_HELP.format(letter=side[-1].upper())), visible=True)

    def show_reading_history(self, letter: str, can_take_back: str | None) -> None:
        """Undo / Redo while reading: Undo takes back the reader's browser reading of the frame
        (``can_take_back``: None when it can, else why not); there is nothing to redo."""
        update(self.undo_button, disabled=can_take_back is not None,
               hint=f"take back your reading {letter} of this frame (key Z)" if can_take_back is None
               else f"Not here: {can_take_back}")
        update(self.redo_button, disabled=True, hint="nothing to redo while reading: draw your box again (key Y)")

    def show_queue(self, flagged: int) -> None:
        update(self.next_button, disabled=flagged == 0)
        update(self.previous_button, disabled=flagged == 0)

    def show_stretch_off(self, why: str) -> None:
        update(self.stretch_text, content=why)
        update(self.stretch_button, disabled=True, label=actions.ACCEPT_STRETCH.label, color=None)

    def show_stretch(self, first: int, last: int, frames: list[int], pending: bool) -> None:
        if not frames:
            text = f"No unflagged proposal to accept in frames {first}-{last}."
        else:
            text = f"**{len(frames)}** unflagged proposal(s) in frames {first}-{last}: {actions.frame_span(frames)}."
        update(self.stretch_text, content=text)
        label = f"Confirm: accept {len(frames)} proposals" if pending else actions.ACCEPT_STRETCH.label
        update(self.stretch_button, disabled=not frames, label=label, color="red" if pending else None)
