"""One connected browser: its reviewer, its view state, its widgets.

Each browser gets a ``ClientSession`` when it connects. The session signs the browser
in (``app.ui.sign_in``: the access token when the server requires one, then the
reviewer's personal key) before anything else is added to that browser's scene or
panel. Afterwards it shows a case and a frame, and turns every button, hotkey and
gesture into a call on the shared ``ReviewApp`` (which owns the workspace and the
frames). Names and messages are shown as plain text (``app.ui.plain_text``).

The screen has a mode: Review (decisions) or, for annotator A or B of the case, reading that
side (``app.ui.reading``): boxes and "not visible" are then the reader's own reading, and the
screen shows nothing of the other reader's work.
"""

from __future__ import annotations

import threading

from annotations.boxes import Box
from annotations.protocol import ACCEPT_PROPOSAL, DISAGREEMENT, NOT_VISIBLE, Proposal
from annotations.readings import BROWSER
from app.ui import actions, keys, reading
from app.ui.camera_view import View
from app.ui.display_panel import DisplayPanel
from app.ui.export_panel import ExportPanel
from app.ui.frame_view import FrameView
from app.ui.frames import FULL_WINDOW
from app.ui.header import header_html, reading_header_html
from app.ui.inset import covering, render_inset
from app.ui.place import PlaceMemory
from app.ui.plain_text import html_lines, html_text, name_html
from app.ui.playback import Playback
from app.ui.propose_panel import ProposePanel
from app.ui.review_panel import ReviewPanel
from app.ui.sign_in import KEY_ITEM, SignInGate, run_javascript
from app.ui.stats_panel import StatsPanel
from app.ui.stretch import Stretch
from app.ui.timeline import STATUS_COLORS, render_timeline, timeline_css


NO_READING_HINT = "reading is for annotator A or B of this case (the roster: tiptrack reviewers)"
READING_HINT = "Review: decide frames | Reading as A / B: enter your own reading, blind to the other reader's"


class ClientSession:
    def __init__(self, app, client):
        self.app = app
        self.client = client
        self.reviewer: str | None = None
        self.case: str | None = None
        self.frame = 0
        self.window, self.level = FULL_WINDOW
        self.state = None  # the FrameState on screen: its revision is what this reviewer saw
        self.reading: str | None = None  # the side this reviewer reads (annotator_a / _b); None: Review mode
        self.states: list = []  # every frame of the case, for the timeline
        self.cursor = actions.FlaggedCursor()
        self.view: FrameView | None = None
        self.stretch = Stretch(self)
        self._timeline_key = None
        self._history: tuple = ((), ())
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
        self.place = PlaceMemory(self.client, self.reviewer)
        place = self.place.load()
        # HTML lines with escaped text, not markdown: names and messages are shown as written.
        self.header = gui.add_html(html_lines(f"Reviewer: <b>{name_html(self.reviewer)}</b>"))
        self.status_line = gui.add_html(html_lines("Ready."))
        self.case_picker = gui.add_dropdown("Case", options=cases or ["(no cases)"], initial_value=cases[0] if cases else None)
        self.mode_picker = gui.add_dropdown("Mode", options=[reading.REVIEW], initial_value=reading.REVIEW, disabled=True,
                                            hint=NO_READING_HINT)
        self.slider = gui.add_slider("Frame", min=0, max=1, step=1, initial_value=0,
                                     hint="click or drag on the timeline to go to a frame")
        self.timeline = gui.add_html("")
        self.playback = Playback(self, gui)
        # Hidden until the first frame is shown, so that no button is pressed before there is a case.
        tabs = gui.add_tab_group(visible=False)
        with tabs.add_tab("Review"):
            self.review = ReviewPanel(self, gui)
        with tabs.add_tab("Display"):
            self.display = DisplayPanel(self, gui)
        with tabs.add_tab("Tracker"):
            self.propose = ProposePanel(self, gui, tracker=place.tracker)
        with tabs.add_tab("Statistics"):
            self.stats = StatsPanel(self, gui)
        with tabs.add_tab("Export"):
            self.export = ExportPanel(self, gui)
        gui.add_button("Sign out", hint="forget your sign-in key in this browser").on_click(lambda _event: self.sign_out())

        self.view = FrameView(self.client, on_box=self._box_given, on_refused=self.say, on_view=self._view_changed)
        self._wire()
        keys.add_commands(gui, self)
        keys.install_shim(self.client, frame_slider_uuid=self.slider._impl.uuid)
        if place.window is not None and place.level is not None:
            self.window, self.level = place.window, place.level
            self.display.window_slider.value, self.display.level_slider.value = round(place.window), round(place.level)
        if cases:
            case = place.case if place.case in cases else cases[0]
            kept = place.view if case == place.case else None
            self.view.kept_view = kept
            self.open_case(case, place.frame if case == place.case else 0)
            if kept is not None:
                self.place.remember(view=kept)
        else:
            self.say("This workspace has no cases yet: add one with tiptrack import.")
        tabs.visible = True

    def _wire(self) -> None:
        @self.case_picker.on_update
        def _(event) -> None:
            if event.client is not None and self.case_picker.value in self.app.case_names():
                self.open_case(self.case_picker.value)

        @self.slider.on_update
        def _(event) -> None:
            if event.client is not None and int(self.slider.value) != self.frame:
                self.playback.stop()
                self.go_to(int(self.slider.value))

        @self.mode_picker.on_update
        def _(event) -> None:
            if event.client is not None:
                self.set_mode(self.mode_picker.value)

    # --- navigation ---------------------------------------------------------------
    @property
    def playing(self) -> bool:
        return self.playback.playing

    def last_frame(self) -> int:
        return self.info.frames - 1 if self.case is not None else 0

    def open_case(self, case: str, frame: int = 0) -> None:
        with self._lock:
            self.playback.stop()
            self.stretch.reset()
            self.case = case
            info = self.app.case_info(case)
            self.info = info
            self.states = self.app.workspace.frame_states(case)
            self.cursor = actions.FlaggedCursor()
            self._timeline_key = None
            self.slider.max = max(info.frames - 1, 1)
            self.slider.disabled = info.frames < 2
            self.playback.button.disabled = info.frames < 2
            for field in (self.review.stretch_from, self.review.stretch_to):
                field.max = max(info.frames - 1, 0)
            if self.case_picker.value != case:
                self.case_picker.value = case
                self.place.remember(view=None)  # another case: its own fitted view
            self._history = self.app.workspace.history(case, self.reviewer)
            remembered = self.place.place.mode if self.place.place.case == case else None
            self._apply_mode(reading.default_mode(self.roles_on(case), remembered))
            self.frame = -1
            self.go_to(frame)
            self.propose.show_models(self.states)
            self.stats.refresh()

    def go_to(self, frame: int) -> None:
        """Show ``frame``: image, boxes, inset, timeline. The hot path of stepping."""
        with self._lock:
            if self.case is None:
                return
            frame = min(max(int(frame), 0), self.info.frames - 1)
            self._direction = 1 if frame >= self.frame else -1
            if frame != self.frame:
                self.status_line.content = ""  # what was said was about the frame left
            self.frame = frame
            self.stretch.seen.add(frame)
            self._set_state(self.app.workspace.frame_state(self.case, frame))
            self._render()
            self.place.remember(case=self.case, frame=frame)

    def _apply_mode(self, mode: str) -> None:
        """Put the mode picker, the banner and ``self.reading`` in ``mode`` (one of this case's options)."""
        options = reading.mode_options(self.roles_on(self.case))
        if mode not in options:
            mode = reading.REVIEW
        self.reading = reading.side_of(mode)
        if list(self.mode_picker.options) != options:
            self.mode_picker.options = options
        if self.mode_picker.value != mode:
            self.mode_picker.value = mode
        self.mode_picker.disabled = len(options) < 2
        self.mode_picker.hint = NO_READING_HINT if len(options) < 2 else READING_HINT
        self.review.show_mode(self.reading)
        self.display.show_mode(self.reading)
        self.place.remember(mode=mode)

    def set_mode(self, mode: str) -> None:
        """The reviewer picked a mode: Review, or reading a side they hold on the case."""
        with self._lock:
            if self.case is None:
                return
            if mode not in reading.mode_options(self.roles_on(self.case)):
                self._apply_mode(reading.REVIEW if self.reading is None else reading.MODE_LABELS[self.reading])
                self.say(f"Not allowed: {self.reviewer} reads no side of case {self.case} ({mode}).")
                return
            self.playback.stop()
            self.stretch.cancel(quiet=True)
            self._apply_mode(mode)
            self.cursor = actions.FlaggedCursor()
            self._timeline_key = None
            self._render()
            self.stats.refresh()
            self.say(f"{mode}: your boxes are your reading {reading.letter(self.reading)}, not decisions."
                     if self.reading is not None else "Review: boxes and keys are decisions.")

    def step(self, direction: int) -> None:
        self.playback.stop()
        with self._lock:  # keys arrive on several threads: each step starts where the one before ended
            self.go_to(self.frame + direction)

    def _shown_proposal(self, state):
        """The proposal to show: the running tracker's (provisional) while it runs, else the stored one."""
        run = self.app.runs.get(self.case)
        if run is None:
            return state.proposal, None
        arrived = run.proposals.get(state.frame)
        if arrived is None:
            return None, run
        return Proposal(arrived.box, arrived.confidence, run.describe(), tuple(arrived.flags)), run

    def _render(self) -> None:
        if self.reading is not None:
            self._render_reading()
            return
        source = self.app.frames(self.case)
        jpeg = source.jpeg(self.frame, self.window, self.level)
        state = self.state
        proposal, running = self._shown_proposal(state)
        boxes = {"a": state.a, "b": state.b, "consensus": state.consensus,
                 "proposal": None if proposal is None else proposal.box, "final": state.box}
        disagree = state.protocol_status == DISAGREEMENT
        if state.box is not None:
            editable = [state.box]
        elif disagree:
            editable = [state.a, state.b]  # the mean of two readers apart is no one's box
            boxes["consensus"] = None
        else:
            editable = [b for b in (state.consensus, boxes["proposal"], state.a, state.b) if b is not None][:1]
        focus = covering([state.box, state.a, state.b]) if disagree else (editable[0] if editable else None)
        inset = render_inset(source.windowed(self.frame, self.window, self.level), boxes, focus)
        absent = None if state.visible else f"tip not visible ({state.status}{', ' + state.decided_by if state.decided_by else ''})"
        refusals = self.app.workspace.refusals(self.case, self.frame, self.reviewer, self.review.buttons)
        if running is not None:
            refusals[ACCEPT_PROPOSAL] = "the tracker is running on this case; its proposals can be accepted when stored"
        queue = actions.review_queue(self.states)
        with self.client.atomic():
            self.view.show_frame(jpeg, self.info.width, self.info.height)
            self.view.show_boxes(boxes, [box for box in editable if box is not None], absent=absent)
            self.review.inset.image = inset
            self.review.show_refusals(refusals)
            self.review.show_history(*self._history)
            self.review.show_queue(len(queue))
            self._render_timeline()
            self.stretch.render()
            self.header.content = header_html(self.reviewer, self.case, self.frame, self.last_frame(), state,
                                              proposal, running, len(queue))
            if int(self.slider.value) != self.frame:
                self.slider.value = self.frame
        source.prefetch(self.frame, self._direction, self.window, self.level)

    def _render_reading(self) -> None:
        """The frame as its reader sees it: the image and their own reading, nothing of the other side's."""
        source = self.app.frames(self.case)
        jpeg = source.jpeg(self.frame, self.window, self.level)
        side = self.reading
        mine = reading.own_reading(self.state, side)
        boxes = {reading.BOX_KEYS[side]: mine.box}
        letter = reading.letter(side)
        absent = f"tip not visible (your reading {letter})" if mine.read and mine.box is None else None
        inset = render_inset(source.windowed(self.frame, self.window, self.level), boxes, mine.box,
                             caption=f"your reading {letter} only")
        not_here = f"you are reading as {letter}: decisions are made in Review mode (Mode, above)"
        refusals = {action: not_here for action in self.review.buttons if action != NOT_VISIBLE}
        if mine.origin is None:
            take_back = f"you have no reading {letter} of this frame"
        elif mine.origin.origin != BROWSER:
            take_back = f"your reading {letter} of this frame is the file {mine.origin.file}: draw over it instead"
        else:
            take_back = None
        unread = reading.unread_frames(self.states, side)
        with self.client.atomic():
            self.view.show_frame(jpeg, self.info.width, self.info.height)
            self.view.show_boxes(boxes, [mine.box] if mine.box is not None else [], absent=absent)
            self.review.inset.image = inset
            self.review.show_refusals(refusals)
            self.review.show_reading_history(letter, take_back)
            self.review.show_queue(len(unread))
            self._render_timeline()
            self.stretch.render()
            self.header.content = reading_header_html(self.reviewer, side, self.case, self.frame, self.last_frame(),
                                                      mine, len(unread))
            if int(self.slider.value) != self.frame:
                self.slider.value = self.frame
        source.prefetch(self.frame, self._direction, self.window, self.level)

    def _set_state(self, state) -> None:
        self.state = state
        if 0 <= state.frame < len(self.states):
            self.states[state.frame] = state

    def _render_timeline(self) -> None:
        if self.reading is not None:  # the reader's own readings, no status or flag made from the other side's
            statuses = reading.timeline_statuses(self.states, self.reading)
            flagged, colors = [False] * len(statuses), reading.READING_COLORS
        else:
            statuses = [s.status for s in self.states]
            flagged, colors = [s.severity > 0 for s in self.states], STATUS_COLORS
        key = (tuple(statuses), tuple(flagged), self.reading)
        if key != self._timeline_key:  # the slider's thumb marks the frame: the strip changes with the states only
            self._timeline_key = key
            strip = render_timeline(statuses, flagged, colors=colors)
            self.timeline.content = timeline_css(self.slider._impl.uuid, strip)

    def step_flagged(self, direction: int) -> None:
        with self._lock:
            if self.case is None:
                return
            self.playback.stop()
            if self.reading is not None:
                target = reading.next_unread(self.states, self.reading, self.frame, direction)
                if target is None:
                    self.say(f"You have read every frame of this case as {reading.letter(self.reading)}.")
                    return
                self.go_to(target)
                left = len(reading.unread_frames(self.states, self.reading))
                self.say(f"Frame {target}: not read yet ({left} frame{'s' if left != 1 else ''} left to read)")
                return
            queue = actions.review_queue(self.states)
            target = self.cursor.step(queue, self.frame, direction)
            if target is None:
                self.say("No flagged frames left in this case.")
                return
            self.go_to(target)
            self.say(f"Flagged frame {target} (severity {self.state.severity:.0f}; "
                     f"{self.cursor.position + 1} of {len(queue)} flagged, most severe first)")

    def set_window(self, window: float, level: float) -> None:
        with self._lock:
            self.window, self.level = window, level
            self.place.remember(window=window, level=level)
            if self.case is not None and self.state is not None:
                self._render()

    def fit_view(self) -> None:
        if self.view is not None:
            self.view.fit()
            self.place.remember(view=None)  # the fitted view, for whatever window comes back

    def _view_changed(self, view: View) -> None:
        self.place.remember(view=view)

    def say(self, text: str) -> None:
        self.status_line.content = html_lines(html_text(text))  # messages name people and cases: plain text

    # --- review actions -----------------------------------------------------------
    def decide(self, action: str, box: Box | None = None) -> None:
        with self._lock:
            if self.state is None or self.reviewer is None:
                return
            if self.reading is not None:
                if action == NOT_VISIBLE:
                    self.save_reading([], actions.SPOKEN[NOT_VISIBLE])
                else:
                    self.say(f"Not saved: you are reading as {reading.letter(self.reading)}; decisions are made in "
                             "Review mode (Mode, above).")
                return
            if action == ACCEPT_PROPOSAL and self.case in self.app.runs:
                self.say("Not saved: the tracker is running on this case; its proposals can be accepted when stored.")
                return
            outcome = actions.decide(
                self.app.workspace, self.case, self.frame, self.reviewer, action,
                expected_revision=self.state.revision, box=box, reason=self.review.reason.value.strip(),
            )
            self.acknowledge(outcome, actions.SPOKEN.get(action, action))
            if outcome.ok and box is None:
                self.review.reason.value = ""

    def _box_given(self, box: Box, action: str) -> None:
        with self._lock:
            if self.reading is not None:
                self.save_reading([box], actions.SPOKEN.get(action, action))
                return
        self.decide(action, box=box)

    def save_reading(self, boxes: list[Box], verb: str) -> None:
        """Save the reader's own reading of the frame shown (``boxes`` empty: tip not visible)."""
        with self._lock:
            if self.state is None or self.reading is None:
                return
            seen = reading.own_reading(self.state, self.reading)
            outcome = reading.save(self.app.workspace, self.case, self.frame, self.reviewer, self.reading, boxes,
                                   seen=seen, verb=verb)
            self.acknowledge(outcome, reading.spoken(self.reading))

    def take_back_reading(self) -> None:
        with self._lock:
            if self.state is None or self.reading is None:
                return
            seen = reading.own_reading(self.state, self.reading)
            outcome = reading.take_back(self.app.workspace, self.case, self.frame, self.reviewer, self.reading, seen=seen)
            self.acknowledge(outcome, reading.spoken(self.reading))

    def take_back(self, which: str) -> None:
        with self._lock:
            if self.case is None:
                return
            if self.reading is not None:  # Z takes back the reading of the frame shown; nothing to redo
                if which == "undo":
                    self.take_back_reading()
                else:
                    self.say("Nothing to redo while reading: draw your box again.")
                return
            undo_frames, redo_frames = self._history
            method = actions.undo if which == "undo" else actions.redo
            outcome = method(self.app.workspace, self.case, self.reviewer, undo_frames if which == "undo" else redo_frames)
            self.acknowledge(outcome, which)

    def acknowledge(self, outcome: actions.Outcome, spoken: str) -> None:
        """Show the store's answer; by now the action is on disk (or was refused)."""
        self._history = self.app.workspace.history(self.case, self.reviewer)
        if outcome.ok:
            frames = list(outcome.frames)
            notice = f"{self.reviewer}: {spoken}, frame{'s' if len(frames) > 1 else ''} {actions.frame_span(frames)}"
            self.app.frames_changed(self.case, frames, by=self, notice=notice)
            if len(frames) > 1:
                self.states = self.app.workspace.frame_states(self.case)
            if outcome.frame != self.frame:
                self.go_to(outcome.frame)
            else:
                self._set_state(outcome.state)
                self._render()
            self.say(outcome.message)
            self.stats.refresh_soon()
            return
        if outcome.conflict:
            title = "Your reading changed elsewhere" if self.reading is not None else "Someone else changed this frame"
            self.client.add_notification(title, outcome.message, color="red", auto_close_seconds=8)
            self.states = self.app.workspace.frame_states(self.case)
            self.go_to(self.frame)  # show the state now in force
        else:
            self._render()
        self.say(outcome.message)

    # --- changes made elsewhere ---------------------------------------------------
    def frames_changed(self, frames: list[int] | None, *, notice: str | None = None) -> None:
        """Another reviewer, a tracker run or another program changed frames of this case: show the
        new states (open frame and timeline) and say who changed the open frame."""
        with self._lock:
            if self.case is None or self.state is None:
                return
            states = self.app.workspace.frame_states(self.case)
            changed = [s.frame for s, old in zip(states, self.states) if s.revision != old.revision]
            before = self.states[self.frame]
            mine_before = None if self.reading is None else reading.own_reading(before, self.reading)
            self.states = states
            self._history = self.app.workspace.history(self.case, self.reviewer)
            self.stretch.changed(changed)
            self.state = states[self.frame]
            self._render()  # the open frame, the timeline and the provisional proposals of a run
            self.propose.show_models(states)
            state = self.state
            if self.reading is not None:  # a reader hears of their own reading only, never of the other side's
                mine = reading.own_reading(state, self.reading)
                if mine.checksum != mine_before.checksum:
                    self.client.add_notification(f"Frame {self.frame} changed",
                                                 f"your reading {reading.letter(self.reading)} is now {mine.describe()}",
                                                 color="blue", auto_close_seconds=5)
                return
            decided_again = (before.decision_id, before.status) != (state.decision_id, state.status)
            if self.frame in changed and (notice is not None or decided_again):  # a new proposal shows in the header
                told = notice or f"frame {self.frame} is now {state.status}" + (
                    f" (by {state.decided_by})" if state.decided_by else "")
                self.client.add_notification(f"Frame {self.frame} changed", told, color="blue", auto_close_seconds=5)
            self.stats.refresh_soon()

    def cases_changed(self, names: list[str]) -> None:
        """Cases were imported (or removed) while the server runs."""
        with self._lock:
            if self.view is None:
                return
            before = set(self.case_picker.options)
            options = names or ["(no cases)"]
            if list(self.case_picker.options) != options:
                self.case_picker.options = options
            if self.case is None and names:
                self.open_case(names[0])
            new = [name for name in names if name not in before]
            if new:
                self.say(f"New case{'s' if len(new) > 1 else ''} in the workspace: {', '.join(new)} (pick it under Case).")

    def close(self) -> None:
        playback = getattr(self, "playback", None)  # absent when the session closes before its panels exist
        if playback is not None:
            playback.stop()
        place = getattr(self, "place", None)
        if place is not None:
            place.cancel()
        stats = getattr(self, "stats", None)
        if stats is not None:
            stats.cancel()
        self.stretch.cancel(quiet=True)
