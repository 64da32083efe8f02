"""The Display tab: window/level, fit view, playback speed and loop, the legends."""

from __future__ import annotations

from app.ui import reading
from app.ui.frames import FULL_WINDOW
from app.ui.inset import BOX_STYLES
from app.ui.timeline import legend_html, status_legend_html


class DisplayPanel:
    def __init__(self, session, gui):
        self.session = session
        self.window_slider = gui.add_slider("Window", min=1, max=255, step=1, initial_value=255)
        self.level_slider = gui.add_slider("Level", min=0, max=255, step=1, initial_value=128)
        self.reset_window = gui.add_button("Reset window")
        self.fit_button = gui.add_button("Fit view", hint="show the whole frame again (key F)")
        session.playback.add_settings(gui)
        gui.add_html(legend_html([(color, name) for color, name, _ in BOX_STYLES.values()], thick=True))
        self.status_legend = gui.add_html(status_legend_html())
        self.window_slider.on_update(self._window_moved)
        self.level_slider.on_update(self._window_moved)
        self.reset_window.on_click(lambda _event: self.show(*FULL_WINDOW))
        self.fit_button.on_click(lambda _event: session.fit_view())

    def _window_moved(self, event) -> None:
        if event.client is not None:
            self.session.set_window(float(self.window_slider.value), float(self.level_slider.value))

    def show_mode(self, side: str | None) -> None:
        """The timeline's legend: review statuses, or while reading, the reader's own readings."""
        content = status_legend_html() if side is None else reading.legend()
        if self.status_legend.content != content:
            self.status_legend.content = content

    def show(self, window: float, level: float) -> None:
        """Set the sliders (a window kept from before, or the reset) and window the frame so."""
        self.window_slider.value, self.level_slider.value = round(window), round(level)
        self.session.set_window(window, level)
