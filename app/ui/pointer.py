"""Where the camera sits and how a pointer position becomes an image coordinate.

The frame lies in the world plane z = 0 with world (x, y) equal to image pixel
coordinates (x right, y down, (0, 0) the top-left corner of the top-left pixel),
which is viser's own OpenCV-style image frame. The camera looks along +z from
z < 0 with its up vector along -y, so the view is straight on and unmirrored.

The viser client adds half a CSS pixel to every pointer position it reports,
so ``screen_to_image`` takes it off again before un-projecting. Camera sizes are
the client's drawing-buffer pixels (CSS pixels times its device pixel ratio,
which it lowers while rendering is slow); screen positions are fractions of the
canvas and do not depend on it. The offset is taken as half a buffer pixel, exact
at a ratio of 1 and off by a fraction of a CSS pixel otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from viser import transforms as tf

POINTER_OFFSET_CSS_PX = 0.5
DEFAULT_FOV_RAD = math.radians(40.0)


@dataclass(frozen=True)
class CameraPose:
    """What is needed to un-project a screen position: a snapshot of one client's camera."""

    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    fov: float  # vertical field of view, radians
    canvas_width: int  # CSS pixels
    canvas_height: int

    @classmethod
    def of(cls, camera) -> "CameraPose":
        """Snapshot of a viser ``CameraHandle``."""
        return cls(
            position=tuple(float(v) for v in camera.position),
            wxyz=tuple(float(v) for v in camera.wxyz),
            fov=float(camera.fov),
            canvas_width=int(camera.image_width),
            canvas_height=int(camera.image_height),
        )


def screen_to_image(pose: CameraPose, screen_x: float, screen_y: float, *, reported: bool = True) -> tuple[float, float]:
    """Image coordinates of the point under a screen position (0..1 across the canvas).

    ``reported`` positions come from the client's pointer events and carry its
    half-CSS-pixel offset; positions the client re-projected itself do not.
    """
    if reported:
        screen_x -= POINTER_OFFSET_CSS_PX / pose.canvas_width
        screen_y -= POINTER_OFFSET_CSS_PX / pose.canvas_height
    tan_half = math.tan(pose.fov / 2.0)
    aspect = pose.canvas_width / pose.canvas_height
    # OpenCV camera frame: +z forward, +x right, +y down.
    direction_camera = np.array([(2.0 * screen_x - 1.0) * tan_half * aspect, (2.0 * screen_y - 1.0) * tan_half, 1.0])
    rotation = tf.SO3(np.asarray(pose.wxyz)).as_matrix()
    direction = rotation @ direction_camera
    origin = np.asarray(pose.position)
    if abs(direction[2]) < 1e-9:
        raise ValueError("the camera looks parallel to the image plane")
    t = -origin[2] / direction[2]
    point = origin + t * direction
    return float(point[0]), float(point[1])


@dataclass(frozen=True)
class StraightView:
    """A straight-on camera that fits a frame into the part of the canvas left of the panel."""

    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, -1.0, 0.0)
    fov: float = DEFAULT_FOV_RAD


def fit_view(
    frame_width: int,
    frame_height: int,
    canvas_width: int,
    canvas_height: int,
    *,
    panel_fraction: float = 0.0,
    margin: float = 0.04,
    fov: float = DEFAULT_FOV_RAD,
) -> StraightView:
    """Camera that shows the whole frame, centred in the canvas area left free by the panel.

    The canvas size the client reports is its drawing buffer, which the client scales
    with its (adaptive) device pixel ratio; so the panel is given as a fraction of the
    canvas width, which does not change with that ratio.
    """
    canvas_width = max(canvas_width, 1)
    canvas_height = max(canvas_height, 1)
    free_width = canvas_width * (1.0 - min(max(panel_fraction, 0.0), 0.6))
    # World units per CSS pixel that make the frame fit both ways.
    scale = max(frame_height / (canvas_height * (1 - 2 * margin)), frame_width / (free_width * (1 - 2 * margin)))
    visible_height = scale * canvas_height
    distance = (visible_height / 2.0) / math.tan(fov / 2.0)
    # Shift the camera right so the frame's centre sits in the middle of the free area.
    shift_css = (canvas_width / 2.0) - (free_width / 2.0)
    center_x = frame_width / 2.0 + shift_css * scale
    center_y = frame_height / 2.0
    return StraightView(position=(center_x, center_y, -distance), look_at=(center_x, center_y, 0.0), fov=fov)


def is_straight(wxyz, tolerance: float = 1e-5) -> bool:
    """True when a camera orientation is the straight-on one (identity, up to sign).

    Tight on purpose: a tilt of 0.01 degrees already moves the far edge of a frame by
    a tenth of a pixel, so anything more is snapped back.
    """
    w, x, y, z = (float(v) for v in wxyz)
    return abs(abs(w) - 1.0) < tolerance and max(abs(x), abs(y), abs(z)) < tolerance


def image_to_screen(pose: CameraPose, x: float, y: float) -> tuple[float, float]:
    """CSS-pixel position on the canvas where image point (x, y) is drawn (the inverse of ``screen_to_image``)."""
    rotation = tf.SO3(np.asarray(pose.wxyz)).as_matrix()
    camera = rotation.T @ (np.array([x, y, 0.0]) - np.asarray(pose.position))
    tan_half = math.tan(pose.fov / 2.0)
    aspect = pose.canvas_width / pose.canvas_height
    screen_x = (camera[0] / camera[2] / (tan_half * aspect) + 1.0) / 2.0
    screen_y = (camera[1] / camera[2] / tan_half + 1.0) / 2.0
    return screen_x * pose.canvas_width, screen_y * pose.canvas_height
