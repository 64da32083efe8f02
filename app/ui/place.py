"""Where a reviewer was: case, frame, view (zoom and pan), window/level, tracker choice and mode, kept in
their browser (localStorage, one entry per reviewer name) so that a reload comes back to it.

Written shortly after it changes (a burst of steps or a wheel zoom writes once), read once
when the reviewer's screen is built. What a browser hands back is checked like any input.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass

from app.ui.camera_view import View

KEY_PREFIX = "tiptrack.place."
WRITE_DELAY_S = 0.4
READ_TIMEOUT_S = 3.0


@dataclass
class Place:
    case: str | None = None
    frame: int = 0
    view: View | None = None
    window: float | None = None
    level: float | None = None
    tracker: str | None = None
    mode: str | None = None  # the mode (Review, Reading as A or B) last used on ``case``

    def to_json(self) -> str:
        return json.dumps({
            "case": self.case, "frame": self.frame, "view": None if self.view is None else self.view.to_dict(),
            "window": self.window, "level": self.level, "tracker": self.tracker,
            "mode": self.mode,
        })

    @classmethod
    def from_json(cls, text: str | None) -> "Place":
        try:
            data = json.loads(text) if text else {}
        except ValueError:
            data = {}
        if not isinstance(data, dict):
            data = {}

        def text_of(key):
            value = data.get(key)
            return value if isinstance(value, str) and value else None

        def number_of(key):
            value = data.get(key)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            return float(value) if ok else None

        frame = data.get("frame")
        return cls(
            case=text_of("case"),
            frame=frame if isinstance(frame, int) and not isinstance(frame, bool) and frame >= 0 else 0,
            view=View.from_dict(data["view"]) if isinstance(data.get("view"), dict) else None,
            window=number_of("window"),
            level=number_of("level"),
            tracker=text_of("tracker"),
            mode=text_of("mode"),
        )


class PlaceMemory:
    def __init__(self, client, reviewer: str):
        self.client = client
        self.key = KEY_PREFIX + reviewer
        self.place = Place()
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()

    def load(self) -> Place:
        try:
            text = self.client.local_storage.get_item(self.key, timeout=READ_TIMEOUT_S)
        except (RuntimeError, TimeoutError):  # storage blocked or the browser left: start afresh
            text = None
        self.place = Place.from_json(text)
        return self.place

    def remember(self, **changes) -> None:
        """Update the place and write it soon (once for a burst of changes)."""
        with self._lock:
            for name, value in changes.items():
                setattr(self.place, name, value)
            if self._timer is None:
                self._timer = threading.Timer(WRITE_DELAY_S, self._write)
                self._timer.daemon = True
                self._timer.start()

    def _write(self) -> None:
        with self._lock:
            self._timer = None
            text = self.place.to_json()
        try:
            self.client.local_storage.set_item(self.key, text)
        except Exception as exc:  # the browser left meanwhile
            print(f"tiptrack: could not keep the reviewer's place: {exc}")

    def cancel(self) -> None:
        """Drop a write still waiting (the browser has gone)."""
        with self._lock:
            timer, self._timer = self._timer, None
        if timer is not None:
            timer.cancel()
