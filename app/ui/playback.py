"""Play: the run at its frame rate (or faster, or slower), once through or round and round."""

from __future__ import annotations

import threading
import time

DEFAULT_FRAME_TIME_MS = 66.7
SPEEDS = {"0.25x": 0.25, "0.5x": 0.5, "1x": 1.0, "2x": 2.0, "4x": 4.0}


class Playback:
    def __init__(self, session, gui):
        self.session = session
        self.playing = False
        self.button = gui.add_button("Play", hint="play the run (space); speed and loop in the Display tab")
        self.button.on_click(lambda _event: self.toggle())
        self.speed = None
        self.loop = None
        self._thread: threading.Thread | None = None

    def add_settings(self, gui) -> None:
        self.speed = gui.add_dropdown("Play speed", options=list(SPEEDS), initial_value="1x",
                                      hint="times the run's own frame rate")
        self.loop = gui.add_checkbox("Loop", initial_value=False, hint="start again from the first frame at the end")

    def toggle(self) -> None:
        if self.playing:
            self.stop()
        else:
            self.start()

    def start(self) -> None:
        session = self.session
        if session.case is None or session.info.frames < 2 or self.playing:
            return
        self.playing = True
        self.button.label = "Pause"
        self._thread = threading.Thread(target=self._play, name="play", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self.playing = False
        self.button.label = "Play"

    def _period_s(self) -> float:
        frame_time = (self.session.info.frame_time_ms or DEFAULT_FRAME_TIME_MS) / 1000.0
        speed = SPEEDS.get(self.speed.value, 1.0) if self.speed is not None else 1.0
        return frame_time / speed

    def _play(self) -> None:
        session = self.session
        if session.frame >= session.last_frame():
            session.go_to(0)  # play from the start, as a video player does at the end
        next_time = time.perf_counter()
        while self.playing and session.app.running:
            if session.frame >= session.last_frame():
                if self.loop is None or not self.loop.value:
                    break
                session.go_to(0)
            else:
                session.go_to(session.frame + 1)
            next_time += self._period_s()
            time.sleep(max(0.0, next_time - time.perf_counter()))
        if self.playing:
            self.stop()
