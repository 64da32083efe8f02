"""One connected browser: its reviewer, its view state, its widgets.

Each browser gets a ``ClientSession`` when it connects. The session signs the browser
in (``app.ui.sign_in``: the access token when the server requires one, then the
reviewer's personal key) before anything else is added to that browser's scene or
panel. Afterwards it shows a case and a frame, and turns every button, hotkey and
gesture into a call on the shared ``ReviewApp`` (which owns the workspace and the
frames). Names and messages are shown as plain text (``app.ui.plain_text``).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from annotations.boxes import Box
from annotations.protocol import DRAW
from app.ui import actions
from app.ui.export_panel import ExportPanel
from app.ui.frame_view import BOX_STYLES, FrameView, render_inset
from app.ui.frames import FULL_WINDOW
from app.ui.plain_text import html_lines, html_text, name_html
from app.ui.propose_panel import ProposePanel
from app.ui.sign_in import KEY_ITEM, SignInGate, run_javascript
from app.ui.stats_panel import StatsPanel
from app.ui.timeline import legend_html, render_timeline, status_legend_html

DEFAULT_FRAME_TIME_MS = 66.7


class ClientSession:
    def __init__(self, app, client):
        self.app = app
        self.client = client
        self.reviewer: str | None = None
        self.case: str | None = None
        self.frame = 0
        self.window, self.level = FULL_WINDOW
        self.state = None  # the FrameState on screen: its revision is what this reviewer saw
        self.states: list = []  # every frame of the case, for the timeline
        self.cursor = actions.FlaggedCursor()
        self.playing = False
        self.view: FrameView | None = None
        self._lock = threading.RLock()
        self._direction = 1

    # --- access: the sign-in gate, then the reviewer ---------------------------------
    def start(self) -> None:
        self.client.gui.configure_theme(control_width="large", show_share_button=False)
        self.gate = SignInGate(self, self._signed_in)
        self.gate.start()

    def _signed_in(self, reviewer) -> None:
        self.reviewer = reviewer.name
        self._build()

    def roles_on(self, case: str) -> frozenset[str]:
        """The signed-in reviewer's roles on ``case`` (annotator_a / annotator_b, reviewer, adjudicator)."""
        return frozenset() if self.reviewer is None else self.app.workspace.roles_on(self.reviewer, case)

    def sign_out(self) -> None:
        """Forget this browser's key and start again at the sign-in gate."""
        self.client.local_storage.remove_item(KEY_ITEM)
        run_javascript(self.client, "window.location.reload();")

    # --- the review screen --------------------------------------------------------
    def _build(self) -> None:
        gui = self.client.gui
        cases = self.app.case_names()
        # HTML lines with escaped text, not markdown: names and messages are shown as written.
        self.header = gui.add_html(html_lines(f"Reviewer: <b>{name_html(self.reviewer)}</b>"))
        self.status_line = gui.add_html(html_lines("Ready."))
        self.case_picker = gui.add_dropdown("Case", options=cases or ["(no cases)"], initial_value=cases[0] if cases else None)
        self.slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0)
        self.timeline = gui.add_image(render_timeline([], [], 0), label=None, format="png")
        gui.add_html(status_legend_html())
        self.play_button = gui.add_button("Play", hint="play at the run's frame rate (space)")
        # Hidden until the first frame is shown, so that no button is pressed before there is a case.
        tabs = gui.add_tab_group(visible=False)
        with tabs.add_tab("Review"):
            self.next_button = gui.add_button(actions.NEXT_FLAGGED.label, hint="key N")
            self.previous_button = gui.add_button(actions.PREVIOUS_FLAGGED.label, hint="shift+N")
            self.inset = gui.add_image(render_inset(_blank(), {}, None), label=None, format="jpeg")
            self.buttons = {}
            for spec in actions.DECISION_BUTTONS:
                self.buttons[spec.action] = gui.add_button(spec.label, hint=f"{spec.description} (key {spec.hotkey})")
            self.reason = gui.add_text("Reason", initial_value="", hint="why you decided so (stored with the decision)")
            self.undo_button = gui.add_button(actions.UNDO.label, hint="key Z")
            self.redo_button = gui.add_button(actions.REDO.label, hint="key Y")
            gui.add_markdown("Drag on the image to draw a box; drag a pink handle to move or resize the label. "
                             "Keys: A, B, C, P, V, K decide; Z/Y undo/redo; N next flagged; arrows step; space plays.")
        with tabs.add_tab("Display"):
            self.window_slider = gui.add_slider("Window", min=1, max=255, step=1, initial_value=255)
            self.level_slider = gui.add_slider("Level", min=0, max=255, step=1, initial_value=128)
            self.reset_window = gui.add_button("Reset window")
            self.fit_button = gui.add_button("Fit view")
            gui.add_html(legend_html([(color, name) for color, name, _ in BOX_STYLES.values()], thick=True))
        with tabs.add_tab("Tracker"):
            self.propose = ProposePanel(self, gui)
        with tabs.add_tab("Statistics"):
            self.stats = StatsPanel(self, gui)
        with tabs.add_tab("Export"):
            self.export = ExportPanel(self, gui)
        gui.add_button("Sign out", hint="forget your sign-in key in this browser").on_click(lambda _event: self.sign_out())

        self.view = FrameView(self.client, on_box_drawn=self._box_drawn, on_box_edited=self._box_edited)
        self._wire()
        if cases:
            self.open_case(cases[0])
        else:
            self.say("This workspace has no cases yet: add one with tiptrack import.")
        tabs.visible = True

    def _wire(self) -> None:
        gui = self.client.gui

        @self.case_picker.on_update
        def _(event) -> None:
            if event.client is not None and self.case_picker.value in self.app.case_names():
                self.open_case(self.case_picker.value)

        @self.slider.on_update
        def _(event) -> None:
            if event.client is not None and int(self.slider.value) != self.frame:
                self.go_to(int(self.slider.value))

        for spec in actions.DECISION_BUTTONS:
            self.buttons[spec.action].on_click(lambda _event, action=spec.action: self.decide(action))
        self.undo_button.on_click(lambda _event: self.take_back("undo"))
        self.redo_button.on_click(lambda _event: self.take_back("redo"))
        self.next_button.on_click(lambda _event: self.step_flagged(+1))
        self.previous_button.on_click(lambda _event: self.step_flagged(-1))
        self.play_button.on_click(lambda _event: self.toggle_play())
        self.fit_button.on_click(lambda _event: self.view.fit())

        @self.window_slider.on_update
        def _(event) -> None:
            if event.client is not None:
                self.set_window(float(self.window_slider.value), self.level)

        @self.level_slider.on_update
        def _(event) -> None:
            if event.client is not None:
                self.set_window(self.window, float(self.level_slider.value))

        @self.reset_window.on_click
        def _(_event) -> None:
            self.window_slider.value, self.level_slider.value = 255, 128
            self.set_window(*FULL_WINDOW)

        commands = [
            *[(spec, lambda action=spec.action: self.decide(action)) for spec in actions.DECISION_BUTTONS],
            (actions.UNDO, lambda: self.take_back("undo")),
            (actions.REDO, lambda: self.take_back("redo")),
            (actions.NEXT_FLAGGED, lambda: self.step_flagged(+1)),
            (actions.PREVIOUS_FLAGGED, lambda: self.step_flagged(-1)),
        ]
        for spec, run in commands:
            command = gui.add_command(spec.label, description=spec.description, hotkey=spec.hotkey, modifier=spec.modifier)
            command.on_trigger(lambda _event, run=run: run())
        for label, key, run in (
            ("Next frame", "arrowright", lambda: self.go_to(self.frame + 1)),
            ("Previous frame", "arrowleft", lambda: self.go_to(self.frame - 1)),
            ("Play or pause", "space", self.toggle_play),
        ):
            gui.add_command(label, hotkey=key).on_trigger(lambda _event, run=run: run())

    # --- navigation ---------------------------------------------------------------
    def open_case(self, case: str) -> None:
        with self._lock:
            self.stop_play()
            self.case = case
            info = self.app.case_info(case)
            self.info = info
            self.states = self.app.workspace.frame_states(case)
            self.cursor = actions.FlaggedCursor()
            self.slider.max = max(info.frames - 1, 1)
            self.slider.disabled = info.frames < 2
            if self.case_picker.value != case:
                self.case_picker.value = case
            self.frame = -1
            self.go_to(0)
            self.stats.refresh()

    def go_to(self, frame: int) -> None:
        """Show ``frame``: image, boxes, inset, timeline. The hot path of stepping."""
        with self._lock:
            if self.case is None:
                return
            frame = min(max(int(frame), 0), self.info.frames - 1)
            self._direction = 1 if frame >= self.frame else -1
            self.frame = frame
            self._set_state(self.app.workspace.frame_state(self.case, frame))
            self._render()

    def _render(self) -> None:
        source = self.app.frames(self.case)
        jpeg = source.jpeg(self.frame, self.window, self.level)
        state = self.state
        boxes = {
            "a": state.a,
            "b": state.b,
            "consensus": state.consensus,
            "proposal": None if state.proposal is None else state.proposal.box,
            "final": state.box,
        }
        editable = state.box or state.consensus or boxes["proposal"] or state.a or state.b
        inset = render_inset(source.windowed(self.frame, self.window, self.level), boxes, editable)
        with self.client.atomic():
            self.view.show_frame(jpeg, self.info.width, self.info.height)
            self.view.show_boxes(boxes, editable)
            self.inset.image = inset
            self._render_timeline()
            self._render_header()
            if int(self.slider.value) != self.frame:
                self.slider.value = self.frame
        source.prefetch(self.frame, self._direction, self.window, self.level)

    def _set_state(self, state) -> None:
        self.state = state
        if 0 <= state.frame < len(self.states):
            self.states[state.frame] = state

    def _render_timeline(self) -> None:
        statuses = [s.status for s in self.states]
        flagged = [s.severity > 0 for s in self.states]
        self.timeline.image = render_timeline(statuses, flagged, self.frame)

    def _render_header(self) -> None:
        state = self.state
        flags = ", ".join(state.flags) if state.flags else "none"
        decided = f" by {name_html(state.decided_by)}" if state.decided_by else ""
        confidence = ""
        if state.proposal is not None and state.proposal.confidence is not None:
            confidence = f" | tracker confidence {state.proposal.confidence:.2f}"
        label = "none" if state.box is None else "[" + ", ".join(f"{v:.1f}" for v in state.box.as_list()) + "]"
        if not state.visible:
            label = "tip not visible"
        self.header.content = html_lines(
            f"Reviewer <b>{name_html(self.reviewer)}</b> | case <b>{html_text(self.case)}</b> | frame <b>{self.frame}</b> of {self.info.frames - 1}",
            f"Status: <b>{state.status}</b>{decided} | severity {state.severity:.0f}{confidence}",
            f"Flags: {html_text(flags)} | label: {label}",
        )

    def step_flagged(self, direction: int) -> None:
        with self._lock:
            if self.case is None:
                return
            queue = [state.frame for state in self.app.workspace.review_queue(self.case)]
            target = self.cursor.step(queue, self.frame, direction)
            if target is None:
                self.say("No more flagged frames in that direction." if queue else "No flagged frames left in this case.")
                return
            self.go_to(target)
            self.say(f"Flagged frame {target} (severity {self.state.severity:.0f}, {len(queue)} flagged)")

    def set_window(self, window: float, level: float) -> None:
        with self._lock:
            self.window, self.level = window, level
            if self.case is not None and self.state is not None:
                self._render()

    # --- play ---------------------------------------------------------------------
    def toggle_play(self) -> None:
        if self.playing:
            self.stop_play()
        else:
            self.playing = True
            self.play_button.label = "Pause"
            threading.Thread(target=self._play, name="play", daemon=True).start()

    def stop_play(self) -> None:
        self.playing = False
        if hasattr(self, "play_button"):
            self.play_button.label = "Play"

    def _play(self) -> None:
        period = (self.info.frame_time_ms or DEFAULT_FRAME_TIME_MS) / 1000.0
        next_time = time.perf_counter()
        while self.playing and self.app.running:
            if self.frame >= self.info.frames - 1:
                break
            self.go_to(self.frame + 1)
            next_time += period
            time.sleep(max(0.0, next_time - time.perf_counter()))
        self.stop_play()

    # --- review actions -----------------------------------------------------------
    def say(self, text: str) -> None:
        self.status_line.content = html_lines(html_text(text))  # messages name people and cases: plain text

    def decide(self, action: str, box: Box | None = None) -> None:
        with self._lock:
            if self.state is None or self.reviewer is None:
                return
            outcome = actions.decide(
                self.app.workspace, self.case, self.frame, self.reviewer, action,
                expected_revision=self.state.revision, box=box, reason=self.reason.value.strip(),
            )
            self._acknowledge(outcome)
            if outcome.ok and action != DRAW:
                self.reason.value = ""

    def take_back(self, which: str) -> None:
        with self._lock:
            if self.case is None:
                return
            method = actions.undo if which == "undo" else actions.redo
            self._acknowledge(method(self.app.workspace, self.case, self.reviewer))

    def _acknowledge(self, outcome: actions.Outcome) -> None:
        """Show the store's answer; by now the action is on disk (or was refused)."""
        if outcome.ok:
            self.app.frames_changed(self.case, [outcome.frame], by=self)
            if outcome.frame != self.frame:
                self.go_to(outcome.frame)
            else:
                self._set_state(outcome.state)
                self._render()
            self.say(outcome.message)
            self.stats.refresh_soon()
            return
        if outcome.conflict:
            self.client.add_notification("Someone else changed this frame", outcome.message, color="red", auto_close_seconds=8)
            self.states = self.app.workspace.frame_states(self.case)
            self.go_to(self.frame)  # show the state now in force
        self.say(outcome.message)

    def _box_drawn(self, box: Box) -> None:
        self.decide(DRAW, box=box)

    def _box_edited(self, box: Box) -> None:
        self.decide(DRAW, box=box)

    # --- changes made elsewhere ---------------------------------------------------
    def frames_changed(self, frames: list[int] | None, *, refresh_view: bool) -> None:
        """Another session or a tracker run changed frames of this case."""
        with self._lock:
            if self.case is None or self.state is None:
                return
            self.states = self.app.workspace.frame_states(self.case)
            if refresh_view and (frames is None or self.frame in frames):
                self.state = self.states[self.frame]
                self._render()
            elif 0 <= self.frame < len(self.states):
                self.states[self.frame] = self.state  # the timeline shows what this reviewer sees
            self._render_timeline()
            self.stats.refresh_soon()

    def close(self) -> None:
        self.playing = False
        stats = getattr(self, "stats", None)  # absent when the session closes before its panels exist
        if stats is not None:
            stats.cancel()


def _blank() -> np.ndarray:
    return np.zeros((64, 64), dtype=np.uint8)
