"""One browser's view of a frame: the image plane, the boxes, their handles and the drag gestures.

The image plane sits in the world plane z = 0 with world (x, y) equal to image pixel
coordinates (see ``app.ui.pointer``); the camera is kept straight and steady by
``app.ui.camera_view``. Boxes are drawn as outlines just in front of the image; each editable
box carries four corner handles and a centre handle of a fixed size on screen, whatever the
zoom. A drag that starts on or near a handle resizes (corner) or moves (centre, or anywhere
inside the box) that box; a drag elsewhere on the image draws a new box. A press on the image that
hardly moves is a click and draws nothing (a grabbed box moves with a nudge of a few screen px), and
a box smaller than ``MIN_BOX_SIDE_PX`` is refused, so a missed handle never replaces a label.
Finished boxes go to the session, named ``draw``, ``move`` or ``resize``.
"""

from __future__ import annotations

import math
import threading
from typing import Callable

import numpy as np

from annotations.boxes import Box
from annotations.protocol import DRAW, MOVE, RESIZE
from app.ui.camera_view import SteadyCamera, View
from app.ui.inset import BOX_STYLES
from app.ui.pointer import CameraPose, screen_to_image

DRAFT_COLOR = (255, 255, 255)
HANDLE_COLOR = (235, 40, 235)
ABSENT_COLOR = (230, 40, 40)
MIN_BOX_SIDE_PX = 4.0  # image px: a smaller box is no tip box (a slip of the hand)
# Sizes on screen, as fractions of the canvas height (constant in CSS pixels: about 10, 22 and
# 8 px in an 800 px window), so the same at any zoom.
HANDLE_SCREEN = 0.012  # the handle's side
GRAB_SCREEN = 0.028  # a press this close to a handle takes the handle
CLICK_SCREEN = 0.01  # a press on the image that moves less than this is a click
NUDGE_SCREEN = 0.0025  # a grabbed box or handle moved this far is moved: a few px of nudge count
CENTRE = 4  # handle index of the centre handle (0-3: corners clockwise from the top-left)


def outline_segments(box: Box, z: float) -> np.ndarray:
    corners = [(box.x1, box.y1), (box.x2, box.y1), (box.x2, box.y2), (box.x1, box.y2)]
    return np.array([[(*corners[i], z), (*corners[(i + 1) % 4], z)] for i in range(4)], dtype=np.float32)


def handle_points(box: Box) -> list[tuple[float, float]]:
    return [(box.x1, box.y1), (box.x2, box.y1), (box.x2, box.y2), (box.x1, box.y2), box.center]


class _Gesture:
    """One drag in progress: what it edits and where it started."""

    def __init__(self, action: str, origin: tuple[float, float], start_screen, box: Box | None = None, handle: int = CENTRE):
        self.action, self.origin, self.start_screen, self.box, self.handle = action, origin, start_screen, box, handle

    def box_at(self, point: tuple[float, float]) -> Box | None:
        if self.action == DRAW:
            return _box_between(self.origin, point)
        return _edited_box(self.box, self.handle, self.origin, point)


class FrameView:
    """Scene nodes of one client, and the gestures on them."""

    def __init__(self, client, *, on_box: Callable[[Box, str], None], on_refused: Callable[[str], None],
                 on_view: Callable[[View], None] | None = None):
        self.client = client
        self.on_box = on_box  # (box, "draw" | "move" | "resize")
        self.on_refused = on_refused
        self.on_view = on_view
        self.width = 0
        self.height = 0
        self.camera = SteadyCamera(client, on_view=self._view_changed)
        self._lock = threading.RLock()
        self._image = None
        self._outlines: dict[str, object] = {}
        self._draft = None
        self._handles: list[list] = []  # per editable box, its five handle nodes
        self._editable: list[Box] = []
        self._handle_side = 0.0
        self._absent: list = []
        self._gesture: _Gesture | None = None
        self.kept_view: View | None = None  # shown instead of the fitted view at the first frame (a reload)

    # --- the image plane ----------------------------------------------------------
    def show_frame(self, jpeg: bytes, width: int, height: int) -> None:
        """Put an already encoded frame on the image plane (no encoding here: it was cached)."""
        with self._lock:
            resized = (width, height) != (self.width, self.height)
            self.width, self.height = width, height
            self.camera.frame_size = (width, height)
            if self._image is None:
                placeholder = np.zeros((2, 2, 3), dtype=np.uint8)
                self._image = self.client.scene.add_image(
                    "/frame", placeholder, render_width=float(width), render_height=float(height), format="jpeg",
                    position=(width / 2.0, height / 2.0, 0.0), cast_shadow=False, receive_shadow=False,
                )
                self._image.on_drag(self._drag_on_image)
            elif resized:
                self._image.render_width = float(width)
                self._image.render_height = float(height)
                self._image.position = (width / 2.0, height / 2.0, 0.0)
            # The frame was encoded ahead (app.ui.frames); hand viser the bytes as they are.
            self._image._data = jpeg
        if resized:
            kept, self.kept_view = self.kept_view, None
            # A kept view goes straight up: fitting first would race the browser's echo of the fit.
            self.restore(kept) if kept is not None else self.fit()

    def fit(self) -> None:
        self.camera.fit()
        self._resize_handles()

    def restore(self, view: View) -> None:
        self.camera.restore(view)
        self._resize_handles()

    def _view_changed(self, view: View) -> None:
        self._resize_handles()
        if self.on_view is not None:
            self.on_view(view)

    def pose(self) -> CameraPose:
        return CameraPose.of(self.client.camera)

    def _screen_scale(self) -> float:
        """Image pixels per unit of canvas height, in the current view."""
        view = self.camera.view
        return view.visible_height() if view is not None else float(max(self.height, 1))

    # --- boxes --------------------------------------------------------------------
    def show_boxes(self, boxes: dict[str, Box | None], editable: list[Box], *, absent: str | None = None) -> None:
        """Outline each box in its colour, put handles on the ``editable`` ones, and mark the frame
        when its label says the tip is not visible (``absent``: the words shown)."""
        with self._lock:
            for kind, (color, _name, thickness) in BOX_STYLES.items():
                box = boxes.get(kind)
                node = self._outlines.get(kind)
                depth = -0.5 - 0.05 * list(BOX_STYLES).index(kind)
                if box is None:
                    if node is not None:
                        node.visible = False
                    continue
                points = outline_segments(box, depth)
                if node is None:
                    self._outlines[kind] = self.client.scene.add_line_segments(
                        f"/boxes/{kind}", points, colors=color, thickness=thickness, thickness_units="screen"
                    )
                else:
                    node.points = points
                    node.visible = True
            self._place_handles(editable)
            self._mark_absent(absent)
            if self._draft is not None and self._gesture is None:
                self._draft.visible = False

    def _place_handles(self, boxes: list[Box]) -> None:
        self._editable = list(boxes)
        side = HANDLE_SCREEN * self._screen_scale()
        while len(self._handles) < len(boxes):
            index = len(self._handles)
            nodes = []
            for handle in range(5):
                node = self.client.scene.add_box(f"/handles/{index}/{handle}", color=HANDLE_COLOR,
                                                 dimensions=(side, side, 0.2), position=(0.0, 0.0, -1.0), opacity=0.75)
                node.on_drag(self._make_handle_drag(index, handle))
                nodes.append(node)
            self._handles.append(nodes)
            self._handle_side = side
        for index, nodes in enumerate(self._handles):
            if index >= len(boxes):
                for node in nodes:
                    node.visible = False
                continue
            for node, (x, y) in zip(nodes, handle_points(boxes[index])):
                node.position = (x, y, -1.0)
                node.visible = True

    def _resize_handles(self) -> None:
        side = HANDLE_SCREEN * self._screen_scale()
        with self._lock:
            if not self._handles or abs(side - self._handle_side) < 0.05 * max(self._handle_side, 1e-6):
                return
            self._handle_side = side
            for nodes in self._handles:
                for node in nodes:
                    node.dimensions = (side, side, 0.2)

    def _mark_absent(self, text: str | None) -> None:
        if text is None:
            for node in self._absent:
                node.visible = False
            return
        border = outline_segments(Box(1.0, 1.0, self.width - 1.0, self.height - 1.0), -0.8)
        if not self._absent:
            self._absent = [
                self.client.scene.add_line_segments("/absent/border", border, colors=ABSENT_COLOR, thickness=4.0,
                                                    thickness_units="screen"),
                self.client.scene.add_label("/absent/text", text, position=(6.0, 6.0, -1.2), anchor="top-left",
                                            font_screen_scale=1.4),
            ]
        else:
            self._absent[0].points = border
            self._absent[1].text = text
            for node in self._absent:
                node.visible = True

    def _show_draft(self, box: Box) -> None:
        points = outline_segments(box, -0.9)
        if self._draft is None:
            self._draft = self.client.scene.add_line_segments(
                "/boxes/draft", points, colors=DRAFT_COLOR, thickness=1.5, thickness_units="screen"
            )
        else:
            self._draft.points = points
            self._draft.visible = True

    # --- gestures -----------------------------------------------------------------
    def _event_point(self, screen_pos) -> tuple[float, float]:
        return screen_to_image(self.pose(), screen_pos[0], screen_pos[1], reported=True)

    def grab_at(self, point: tuple[float, float]) -> tuple[Box, int] | None:
        """The editable box and handle a press at ``point`` (image px) takes: the nearest handle within
        reach, else the centre of a box the point lies in; None: the press draws a new box."""
        reach = GRAB_SCREEN * self._screen_scale()
        best = None
        for box in self._editable:
            for handle, (x, y) in enumerate(handle_points(box)):
                distance = math.hypot(point[0] - x, point[1] - y)
                if distance <= reach and (best is None or distance < best[0]):
                    best = (distance, box, handle)
        if best is not None:
            return best[1], best[2]
        for box in self._editable:
            if box.x1 <= point[0] <= box.x2 and box.y1 <= point[1] <= box.y2:
                return box, CENTRE
        return None

    def _drag_on_image(self, event) -> None:
        if event.phase == "start":
            # The hit point on the plane is exact (no pointer offset): world == image coordinates.
            origin = (float(event.start_position[0]), float(event.start_position[1]))
            grabbed = self.grab_at(origin)
            if grabbed is None:
                self._gesture = _Gesture(DRAW, origin, event.start_screen_pos)
            else:
                box, handle = grabbed
                self._gesture = _Gesture(MOVE if handle == CENTRE else RESIZE, origin, event.start_screen_pos, box, handle)
            return
        self._follow(event)

    def _make_handle_drag(self, index: int, handle: int):
        def dragged(event) -> None:
            if event.phase == "start":
                if index < len(self._editable):
                    grab = self._event_point(event.end_screen_pos)
                    self._gesture = _Gesture(MOVE if handle == CENTRE else RESIZE, grab, event.start_screen_pos,
                                             self._editable[index], handle)
                return
            self._follow(event)

        return dragged

    def _follow(self, event) -> None:
        """After a gesture's start: the box kept inside the image, shown as a draft while the pointer
        moves, judged and handed on when it is released."""
        gesture = self._gesture
        if gesture is None:
            return
        box = gesture.box_at(self._event_point(event.end_screen_pos))
        if box is not None:
            box = box.clipped(self.width, self.height)
        if event.phase == "update":
            if box is not None:
                with self._lock:
                    self._show_draft(box)
            return
        self._gesture = None
        if self._draft is not None:
            self._draft.visible = False
        if self._travel(gesture.start_screen, event.end_screen_pos) < (CLICK_SCREEN if gesture.action == DRAW
                                                                       else NUDGE_SCREEN):
            return  # a click, not a drag: nothing drawn, nothing moved
        if box is None or min(box.width, box.height) < MIN_BOX_SIDE_PX:
            size = "nothing" if box is None else f"{box.width:.1f} x {box.height:.1f} px"
            verb = "drawn" if gesture.action == DRAW else "changed"
            self.on_refused(f"Not {verb}: the box would be {size}; a tip box is at least {MIN_BOX_SIDE_PX:g} px a side. "
                            "The label is unchanged.")
            return
        if gesture.action != DRAW and box == gesture.box:
            return
        self.on_box(box, gesture.action)

    def _travel(self, start, end) -> float:
        """How far the pointer went, as a fraction of the canvas height."""
        canvas = self.camera.canvas()
        aspect = canvas[0] / canvas[1] if canvas else 1.0
        return math.hypot((end[0] - start[0]) * aspect, end[1] - start[1])

    def remove(self) -> None:
        with self._lock:
            nodes = [self._image, self._draft, *self._outlines.values(), *self._absent]
            nodes += [node for handles in self._handles for node in handles]
            for node in nodes:
                if node is not None:
                    node.remove()
            self._image, self._draft, self._outlines, self._handles, self._absent = None, None, {}, [], []
            self.width = self.height = 0


def _box_between(a: tuple[float, float], b: tuple[float, float]) -> Box | None:
    if math.isclose(a[0], b[0]) or math.isclose(a[1], b[1]):
        return None
    return Box.from_corners(a[0], a[1], b[0], b[1])


def _edited_box(original: Box, handle: int, grab: tuple[float, float], point: tuple[float, float]) -> Box | None:
    """The box after dragging one of its handles (0-3 corners clockwise from top-left, 4 centre)."""
    if handle == CENTRE:
        return original.translated(point[0] - grab[0], point[1] - grab[1])
    corners = [(original.x1, original.y1), (original.x2, original.y1), (original.x2, original.y2), (original.x1, original.y2)]
    opposite = corners[(handle + 2) % 4]
    dx, dy = point[0] - grab[0], point[1] - grab[1]
    moved = (corners[handle][0] + dx, corners[handle][1] + dy)
    return _box_between(opposite, moved)
