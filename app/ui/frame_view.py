"""One browser's view of a frame: the image plane, the boxes, the drag gestures, the inset.

The image plane sits in the world plane z = 0 with world (x, y) equal to image
pixel coordinates (see ``app.ui.pointer``). Boxes are drawn as outlines just in
front of it; the editable box carries corner and centre handles. Dragging on the
image draws a new box; dragging a handle moves or resizes the box. Both report a
finished ``Box`` to the session, which writes it to the store.
"""

from __future__ import annotations

import math
import threading
from typing import Callable

import cv2
import numpy as np

from annotations.boxes import Box
from app.ui.pointer import CameraPose, fit_view, is_straight, screen_to_image

# kind -> (colour, legend name, outline thickness in screen px)
BOX_STYLES: dict[str, tuple[tuple[int, int, int], str, float]] = {
    "a": ((255, 140, 0), "annotator A", 2.0),
    "b": ((0, 150, 255), "annotator B", 2.0),
    "consensus": ((40, 200, 70), "consensus", 2.0),
    "proposal": ((250, 230, 0), "tracker proposal", 2.0),
    "final": ((235, 40, 235), "final label", 3.0),
}
DRAFT_COLOR = (255, 255, 255)
HANDLE_COLOR = (235, 40, 235)
MIN_BOX_SIDE = 1.0  # px; a shorter drag is a click, not a box
PANEL_FRACTION = 0.3  # the floating control panel covers about this much of the canvas width (1280 px window)
INSET_SIZE = 240


def outline_segments(box: Box, z: float) -> np.ndarray:
    corners = [(box.x1, box.y1), (box.x2, box.y1), (box.x2, box.y2), (box.x1, box.y2)]
    points = np.array([[(*corners[i], z), (*corners[(i + 1) % 4], z)] for i in range(4)], dtype=np.float32)
    return points


class FrameView:
    """Scene nodes of one client, and the gestures on them."""

    def __init__(
        self,
        client,
        *,
        on_box_drawn: Callable[[Box], None],
        on_box_edited: Callable[[Box], None],
    ):
        self.client = client
        self.on_box_drawn = on_box_drawn
        self.on_box_edited = on_box_edited
        self.width = 0
        self.height = 0
        self._lock = threading.Lock()
        self._image = None
        self._outlines: dict[str, object] = {}
        self._draft = None
        self._handles: list = []
        self._editable: Box | None = None
        self._drag_origin: tuple[float, float] | None = None
        self._edit_start: tuple[Box, tuple[float, float]] | None = None
        self._canvas_size: tuple[int, int] | None = None
        self._fitting = False
        client.camera.on_update(self._camera_moved)

    # --- the image plane ----------------------------------------------------------
    def show_frame(self, jpeg: bytes, width: int, height: int) -> None:
        """Put an already encoded frame on the image plane (no encoding here: it was cached)."""
        with self._lock:
            resized = (width, height) != (self.width, self.height)
            self.width, self.height = width, height
            if self._image is None:
                placeholder = np.zeros((2, 2, 3), dtype=np.uint8)
                self._image = self.client.scene.add_image(
                    "/frame",
                    placeholder,
                    render_width=float(width),
                    render_height=float(height),
                    format="jpeg",
                    position=(width / 2.0, height / 2.0, 0.0),
                    cast_shadow=False,
                    receive_shadow=False,
                )
                self._image.on_drag(self._drag_on_image)
            elif resized:
                self._image.render_width = float(width)
                self._image.render_height = float(height)
                self._image.position = (width / 2.0, height / 2.0, 0.0)
            # The frame was encoded ahead (app.ui.frames); hand viser the bytes as they are.
            self._image._data = jpeg
        if resized:
            self.fit()

    # --- camera -------------------------------------------------------------------
    def fit(self) -> None:
        """Straight-on view of the whole frame, left of the control panel."""
        camera = self.client.camera
        try:
            canvas = (camera.image_width, camera.image_height)
        except AssertionError:  # no camera message from this browser yet; fitted on its first
            return
        if not self.width or not canvas[0]:
            return
        view = fit_view(self.width, self.height, canvas[0], canvas[1], panel_fraction=PANEL_FRACTION)
        self._canvas_size = canvas
        self._fitting = True
        with self.client.atomic():
            camera.fov = view.fov
            camera.up_direction = view.up
            camera.position = view.position
            camera.look_at = view.look_at
        self._fitting = False

    def _camera_moved(self, camera) -> None:
        # Orbiting would break the straight view the pointer mapping relies on: snap back.
        # Zooming and panning keep the view straight and are left alone.
        canvas = (camera.image_width, camera.image_height)
        if self._fitting:
            return
        if canvas != self._canvas_size or not is_straight(camera.wxyz):
            self.fit()

    def pose(self) -> CameraPose:
        return CameraPose.of(self.client.camera)

    # --- boxes --------------------------------------------------------------------
    def show_boxes(self, boxes: dict[str, Box | None], editable: Box | None) -> None:
        with self._lock:
            for kind, (color, _name, thickness) in BOX_STYLES.items():
                box = boxes.get(kind)
                handle = self._outlines.get(kind)
                depth = -0.5 - 0.05 * list(BOX_STYLES).index(kind)
                if box is None:
                    if handle is not None:
                        handle.visible = False
                    continue
                points = outline_segments(box, depth)
                if handle is None:
                    self._outlines[kind] = self.client.scene.add_line_segments(
                        f"/boxes/{kind}", points, colors=color, thickness=thickness, thickness_units="screen"
                    )
                else:
                    handle.points = points
                    handle.visible = True
            self._place_handles(editable)
            if self._draft is not None:
                self._draft.visible = False

    def _handle_size(self) -> float:
        return max(2.0, 0.007 * max(self.width, self.height))

    def _place_handles(self, box: Box | None) -> None:
        self._editable = box
        if box is None:
            for handle in self._handles:
                handle.visible = False
            return
        positions = [(box.x1, box.y1), (box.x2, box.y1), (box.x2, box.y2), (box.x1, box.y2), box.center]
        size = self._handle_size()
        if not self._handles:
            for index, (x, y) in enumerate(positions):
                handle = self.client.scene.add_box(
                    f"/handles/{index}",
                    color=HANDLE_COLOR,
                    dimensions=(size, size, 0.2),
                    position=(x, y, -1.0),
                    opacity=0.75,
                )
                handle.on_drag(self._make_handle_drag(index))
                self._handles.append(handle)
        else:
            for handle, (x, y) in zip(self._handles, positions):
                handle.position = (x, y, -1.0)
                handle.visible = True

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

    def _clip(self, box: Box) -> Box | None:
        return box.clipped(self.width, self.height)

    def _drag_on_image(self, event) -> None:
        if event.phase == "start":
            # The hit point on the plane is exact (no pointer offset): world == image coordinates.
            self._drag_origin = (float(event.start_position[0]), float(event.start_position[1]))
            return
        if self._drag_origin is None:
            return
        box = _box_between(self._drag_origin, self._event_point(event.end_screen_pos))
        self._follow_drag(event, box, self._finish_drawing)

    def _finish_drawing(self, box: Box | None) -> None:
        self._drag_origin = None
        if box is not None and box.width >= MIN_BOX_SIDE and box.height >= MIN_BOX_SIDE:
            self.on_box_drawn(box)
        elif self._draft is not None:
            self._draft.visible = False

    def _make_handle_drag(self, index: int):
        def dragged(event) -> None:
            if event.phase == "start":
                if self._editable is not None:
                    self._edit_start = (self._editable, self._event_point(event.end_screen_pos))
                return
            if self._edit_start is None:
                return
            original, grab = self._edit_start
            box = _edited_box(original, index, grab, self._event_point(event.end_screen_pos))
            self._follow_drag(event, box, lambda edited: self._finish_editing(original, edited))

        return dragged

    def _finish_editing(self, original: Box, box: Box | None) -> None:
        self._edit_start = None
        if box is not None and box != original:
            self.on_box_edited(box)

    def _follow_drag(self, event, box: Box | None, finish) -> None:
        """What both gestures do after their start: the box kept inside the image, shown as a
        draft while the pointer moves, handed to ``finish`` when it is released."""
        if box is not None:
            box = self._clip(box)
        if event.phase == "update":
            if box is not None:
                self._show_draft(box)
            return
        finish(box)

    def remove(self) -> None:
        with self._lock:
            for node in [self._image, self._draft, *self._outlines.values(), *self._handles]:
                if node is not None:
                    node.remove()
            self._image, self._draft, self._outlines, self._handles = None, None, {}, []
            self.width = self.height = 0


def _box_between(a: tuple[float, float], b: tuple[float, float]) -> Box | None:
    if math.isclose(a[0], b[0]) or math.isclose(a[1], b[1]):
        return None
    return Box.from_corners(a[0], a[1], b[0], b[1])


def _edited_box(original: Box, handle: int, grab: tuple[float, float], point: tuple[float, float]) -> Box | None:
    """The box after dragging one of its handles (0-3 corners clockwise from top-left, 4 centre)."""
    if handle == 4:
        return original.translated(point[0] - grab[0], point[1] - grab[1])
    corners = [(original.x1, original.y1), (original.x2, original.y1), (original.x2, original.y2), (original.x1, original.y2)]
    opposite = corners[(handle + 2) % 4]
    dx, dy = point[0] - grab[0], point[1] - grab[1]
    moved = (corners[handle][0] + dx, corners[handle][1] + dy)
    return _box_between(opposite, moved)


def render_inset(frame: np.ndarray, boxes: dict[str, Box | None], focus: Box | None, *, size: int = INSET_SIZE,
                 caption: str = "") -> np.ndarray:
    """RGB strip: the magnified crop around the tip with the boxes in their colours, and their legend beside it."""
    height, width = frame.shape[:2]
    if focus is None:
        cx, cy, side = width / 2.0, height / 2.0, min(width, height) / 4.0
    else:
        cx, cy = focus.center
        side = max(32.0, 3.0 * max(focus.width, focus.height), min(width, height) / 16.0)
    side_px = int(round(min(side, width, height)))
    x0 = int(round(min(max(cx - side_px / 2, 0), max(width - side_px, 0))))
    y0 = int(round(min(max(cy - side_px / 2, 0), max(height - side_px, 0))))
    crop = frame[y0 : y0 + side_px, x0 : x0 + side_px]
    zoom = size / side_px
    inset = cv2.resize(crop, (size, size), interpolation=cv2.INTER_NEAREST if zoom >= 2 else cv2.INTER_LINEAR)
    inset = cv2.cvtColor(inset, cv2.COLOR_GRAY2RGB)
    for kind, (color, _name, thickness) in BOX_STYLES.items():
        box = boxes.get(kind)
        if box is None:
            continue
        p1 = (int(round((box.x1 - x0) * zoom)), int(round((box.y1 - y0) * zoom)))
        p2 = (int(round((box.x2 - x0) * zoom)) - 1, int(round((box.y2 - y0) * zoom)) - 1)
        cv2.rectangle(inset, p1, p2, color, 2 if kind == "final" else 1, lineType=cv2.LINE_AA)
    legend = np.full((size, size, 3), 255, dtype=np.uint8)
    font, scale = cv2.FONT_HERSHEY_SIMPLEX, size / 400.0
    line = int(size / 7.5)
    for row, (kind, (color, name, _)) in enumerate(BOX_STYLES.items()):
        y = int(line * (row + 0.9))
        present = boxes.get(kind) is not None
        cv2.rectangle(legend, (10, y - line // 3), (10 + line // 2, y + line // 6), color, -1 if present else 2)
        cv2.putText(legend, name, (18 + line // 2, y + line // 8), font, scale, (30, 30, 30) if present else (150, 150, 150),
                    1, cv2.LINE_AA)
    cv2.putText(legend, caption or f"x{zoom:.1f} around the tip", (10, int(line * 6.2)), font, scale * 0.9,
                (90, 90, 90), 1, cv2.LINE_AA)
    return np.concatenate([inset, np.full((size, 6, 3), 255, dtype=np.uint8), legend], axis=1)
