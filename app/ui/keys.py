"""The review keys: one viser command per key, and the browser side that makes them work wherever
focus is (``browser_shim.js``: a focused tab or slider, the camera controls, do not take them).

Keys are those a reviewer expects of a video review tool: the arrows step, Home/End go to the
first and last frame, space plays, N / Shift+N walk the flagged frames; the decision keys are the
buttons' own (``app.ui.actions``). Text fields keep every key.
"""

from __future__ import annotations

import json
from pathlib import Path

from viser import _messages

from app.ui import actions

SHIM = Path(__file__).with_name("browser_shim.js")


def install_shim(client, *, frame_slider_uuid: str) -> None:
    """Run the browser side once in this client (again on a reconnect: it keeps one copy)."""
    config = json.dumps({"frameSlider": frame_slider_uuid})
    source = SHIM.read_text(encoding="utf-8").replace("__CONFIG__", config)
    # viser's own message for running a script in the client (it loads plotly.js with it).
    client._websock_connection.queue_message(_messages.RunJavascriptMessage(source=source))


def add_commands(gui, session) -> None:
    """Register every review key of ``session`` (a ``ClientSession``)."""
    commands = [
        *[(spec, lambda action=spec.action: session.decide(action)) for spec in actions.DECISION_BUTTONS],
        (actions.UNDO, lambda: session.take_back("undo")),
        (actions.REDO, lambda: session.take_back("redo")),
        (actions.NEXT_FLAGGED, lambda: session.step_flagged(+1)),
        (actions.PREVIOUS_FLAGGED, lambda: session.step_flagged(-1)),
        (actions.ACCEPT_STRETCH, session.stretch.press),
        (actions.CANCEL, session.stretch.cancel),
        (actions.NEXT_FRAME, lambda: session.step(+1)),
        (actions.PREVIOUS_FRAME, lambda: session.step(-1)),
        (actions.FIRST_FRAME, lambda: session.go_to(0)),
        (actions.LAST_FRAME, lambda: session.go_to(session.last_frame())),
        (actions.PLAY, session.playback.toggle),
        (actions.FIT, session.fit_view),
    ]
    for spec, run in commands:
        command = gui.add_command(spec.label, description=spec.description, hotkey=spec.hotkey, modifier=spec.modifier)
        command.on_trigger(lambda _event, run=run: run())
