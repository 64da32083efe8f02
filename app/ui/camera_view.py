"""A steady view of the frame for one browser: straight on, zoomed and panned only by the reviewer.

The pointer mapping (``app.ui.pointer``) needs the camera to look straight at the image plane,
so an orbit (a drag on the background) is undone, back to the reviewer's last straight view:
the zoom and pan they chose survive it, as they survive frame steps, decisions and draws
(nothing else moves the camera). The browser's canvas changes size when its pixel ratio
adapts to the rendering load; that changes nothing of what is seen, so the view stays. Only
a view still fitted to the frame is fitted again when the window's shape changes.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Callable

from app.ui.pointer import fit_view, is_straight

PANEL_FRACTION = 0.3  # the floating control panel covers about this much of the canvas width


@dataclass(frozen=True)
class View:
    """A straight-on camera: where it is, where it looks, its vertical field of view (radians)."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    fov: float

    def to_dict(self) -> dict:
        return {"position": list(self.position), "look_at": list(self.look_at), "fov": self.fov}

    @classmethod
    def from_dict(cls, data) -> "View | None":
        """The view a browser kept, or None when it is not a usable straight view."""
        try:
            position = tuple(float(v) for v in data["position"])
            look_at = tuple(float(v) for v in data["look_at"])
            fov = float(data["fov"])
        except (KeyError, TypeError, ValueError):
            return None
        values = (*position, *look_at, fov)
        if len(position) != 3 or len(look_at) != 3 or not all(math.isfinite(v) for v in values):
            return None
        # Straight on, within the float noise of a browser's pan (a few 1e-6 image px)
        if not 0.01 < fov < 3.0 or position[2] >= 0 or abs(position[0] - look_at[0]) > 1e-3 \
                or abs(position[1] - look_at[1]) > 1e-3:
            return None
        return cls(position, (position[0], position[1], look_at[2]), fov)

    @property
    def distance(self) -> float:
        return abs(self.position[2])

    def visible_height(self) -> float:
        """World units (image pixels) from the top to the bottom of the canvas."""
        return 2.0 * self.distance * math.tan(self.fov / 2.0)


class SteadyCamera:
    def __init__(self, client, on_view: Callable[[View], None] | None = None):
        self.client = client
        self.on_view = on_view  # told of every straight view the browser reports (zoom, pan, restore)
        self.frame_size: tuple[int, int] | None = None
        self.view: View | None = None  # the reviewer's last straight view
        self.fitted = True  # the view is the fitted one (the reviewer has not zoomed or panned)
        self._aspect: float | None = None
        self._setting = False
        self._lock = threading.Lock()
        client.camera.on_update(self._camera_moved)

    def canvas(self) -> tuple[int, int] | None:
        camera = self.client.camera
        try:
            size = (camera.image_width, camera.image_height)
        except AssertionError:  # no camera message from this browser yet
            return None
        return size if size[0] and size[1] else None

    def fit(self) -> None:
        """Straight-on view of the whole frame, left of the control panel."""
        canvas = self.canvas()
        if canvas is None or self.frame_size is None:
            return
        fitted = fit_view(*self.frame_size, *canvas, panel_fraction=PANEL_FRACTION)
        self._set(View(fitted.position, fitted.look_at, fitted.fov))
        self.fitted = True

    def restore(self, view: View) -> None:
        """Show a view kept from before (a reload); the reviewer's zoom and pan come back with it."""
        self._set(view)
        self.fitted = False

    def _set(self, view: View) -> None:
        camera = self.client.camera
        with self._lock:
            self._setting = True
            try:
                with self.client.atomic():
                    camera.fov = view.fov
                    camera.up_direction = (0.0, -1.0, 0.0)
                    camera.position = view.position
                    camera.look_at = view.look_at
            finally:
                self._setting = False
            self.view = view

    def _camera_moved(self, camera) -> None:
        if self._setting:
            return
        canvas = (camera.image_width, camera.image_height)
        if not canvas[0] or not canvas[1]:
            return
        aspect = canvas[0] / canvas[1]
        reshaped = self._aspect is not None and abs(aspect - self._aspect) > 0.01
        self._aspect = aspect
        if self.view is None or (reshaped and self.fitted):
            self.fit()
            return
        if not is_straight(camera.wxyz):
            self._set(self.view)  # an orbit: back to the reviewer's straight view, zoom and pan kept
            return
        view = View(tuple(float(v) for v in camera.position), tuple(float(v) for v in camera.look_at), float(camera.fov))
        if _moved(view, self.view):
            self.view = view
            self.fitted = False
            if self.on_view is not None:
                self.on_view(view)


def _moved(view: View, before: View, tolerance: float = 1e-3) -> bool:
    return any(abs(a - b) > tolerance for a, b in zip((*view.position, *view.look_at, view.fov),
                                                       (*before.position, *before.look_at, before.fov)))
