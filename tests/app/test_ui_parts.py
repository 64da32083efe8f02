"""The review UI's parts that need no browser: pointer mapping, access, frames, timeline, flagged walk."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from annotations.boxes import Box
from annotations.errors import BadInputError
from app.ui.actions import FlaggedCursor
from app.ui.frame_view import _edited_box
from app.ui.inset import render_inset
from app.ui.frames import FrameSource, window_level_lut
from app.ui.pointer import POINTER_OFFSET_CSS_PX, CameraPose, fit_view, image_to_screen, is_straight, screen_to_image
from app.loopback import is_loopback
from app.ui.server import access_token
from app.ui.timeline import STATUS_COLORS, render_timeline, timeline_css


def pose_for(frame_size=(512, 512), canvas=(1280, 800)) -> CameraPose:
    view = fit_view(*frame_size, *canvas, panel_fraction=0.3)
    return CameraPose(position=view.position, wxyz=(1.0, 0.0, 0.0, 0.0), fov=view.fov,
                      canvas_width=canvas[0], canvas_height=canvas[1])


def test_fitted_view_shows_the_whole_frame_left_of_the_panel():
    pose = pose_for()
    left, top = image_to_screen(pose, 0, 0)
    right, bottom = image_to_screen(pose, 512, 512)
    free = 1280 * 0.7
    assert 0 <= left < right <= free and 0 <= top < bottom <= 800
    assert right - left == pytest.approx(bottom - top)  # square pixels, no stretch
    assert (left + right) / 2 == pytest.approx(free / 2)
    # The same view at another device pixel ratio (the client reports buffer pixels).
    half = pose_for(canvas=(640, 400))
    assert image_to_screen(half, 512, 512)[0] == pytest.approx(right / 2)


@pytest.mark.parametrize("point", [(0.0, 0.0), (100.25, 37.5), (511.9, 300.0)])
def test_pointer_mapping_inverts_the_projection_and_takes_off_the_half_pixel(point):
    pose = pose_for()
    css_x, css_y = image_to_screen(pose, *point)
    reported = ((css_x + POINTER_OFFSET_CSS_PX) / pose.canvas_width, (css_y + POINTER_OFFSET_CSS_PX) / pose.canvas_height)
    assert screen_to_image(pose, *reported) == pytest.approx(point, abs=1e-6)
    unshifted = screen_to_image(pose, css_x / pose.canvas_width, css_y / pose.canvas_height, reported=False)
    assert unshifted == pytest.approx(point, abs=1e-6)


def test_pointer_mapping_of_a_panned_and_zoomed_camera():
    pose = pose_for()
    panned = CameraPose((pose.position[0] + 40, pose.position[1] - 25, pose.position[2] * 0.5), pose.wxyz, pose.fov,
                        pose.canvas_width, pose.canvas_height)
    css = image_to_screen(panned, 250.0, 260.0)
    assert screen_to_image(panned, css[0] / 1280, css[1] / 800, reported=False) == pytest.approx((250.0, 260.0))


def test_is_straight():
    assert is_straight((1.0, 0.0, 0.0, 0.0)) and is_straight((-1.0, 0.0, 0.0, 0.0))
    tilted = (math.cos(0.05), math.sin(0.05), 0.0, 0.0)
    assert not is_straight(tilted)


def test_access_token_is_required_off_loopback():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4") and not is_loopback("example.org")
    assert access_token("127.0.0.1", None) == (None, False)
    token, generated = access_token("0.0.0.0", None)
    assert generated and len(token) >= 16
    assert access_token("0.0.0.0", None)[0] != token
    assert access_token("0.0.0.0", " given-given-given ") == ("given-given-given", False)
    assert access_token("127.0.0.1", "forced-forced-forced") == ("forced-forced-forced", False)
    for short in ("  ", "given", "fifteen-chars15"):  # tokens shorter than 16 characters are refused
        with pytest.raises(BadInputError, match="at least 16 characters"):
            access_token("0.0.0.0", short)


def test_window_level():
    identity = window_level_lut(255, 127.5)
    assert np.array_equal(identity, np.arange(256))
    narrow = window_level_lut(64, 100)
    assert narrow[68] == 0 and narrow[132] == 255 and narrow[100] == 128


class FakeFrames:
    """A numpy sequence (what the UI needs of annotations.sequence: len and frame)."""

    def __init__(self, count=20, size=64):
        self.images = [np.full((size, size), i * 10 % 256, dtype=np.uint8) for i in range(count)]
        self.reads = 0

    def __len__(self):
        return len(self.images)

    def frame(self, index):
        self.reads += 1
        return self.images[index]


def test_frames_are_encoded_ahead_of_the_reviewer():
    import cv2

    sequence = FakeFrames()
    source = FrameSource(sequence, ahead=5, behind=1)
    try:
        first = source.jpeg(3, 255, 127.5)
        decoded = cv2.imdecode(np.frombuffer(first, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert abs(int(decoded.mean()) - 30) <= 1
        source.prefetch(3, +1, 255, 127.5)
        deadline = time.monotonic() + 10
        while not all(source.is_ready(i, 255, 127.5) for i in range(4, 9)):
            assert time.monotonic() < deadline, "frames 4-8 encoded ahead"
            time.sleep(0.01)
        reads = sequence.reads
        source.jpeg(5, 255, 127.5)
        assert sequence.reads == reads  # served from the cache
        assert len(source.read_all()) == 20
    finally:
        source.close()


def test_timeline_colours_each_frame_by_status_where_the_slider_puts_it():
    statuses = ["confirmed", "disagreement", "single_a", "adjudicated", "unlabeled"]
    strip = render_timeline(statuses, [False, True, True, False, False], width=400, height=30)
    assert strip.shape == (30, 400, 3)
    # Frame i is centred at i / 4 of the width, as the slider's thumb for value i: half cells at the ends.
    assert tuple(strip[15, 20]) == STATUS_COLORS["confirmed"] and tuple(strip[15, 60]) == STATUS_COLORS["disagreement"]
    assert tuple(strip[15, 100]) == STATUS_COLORS["disagreement"] and tuple(strip[15, 200]) == STATUS_COLORS["single_a"]
    assert tuple(strip[15, 395]) == STATUS_COLORS["unlabeled"]
    assert strip[1, 100].max() < 60 and tuple(strip[1, 20]) == STATUS_COLORS["confirmed"]  # flag tick on flagged frames only
    css = timeline_css("slider-1", strip)
    assert css.startswith("<style>") and '[id="slider-1"] .mantine-Slider-track{' in css and "base64," in css


def test_flagged_walk_in_severity_order_wraps_around_both_ways():
    cursor = FlaggedCursor()
    queue = [7, 2, 9]  # most severe first
    assert cursor.step(queue, current=0, direction=+1) == 7
    assert cursor.step(queue, current=7, direction=+1) == 2
    # frame 2 decided: it leaves the queue, the next one moves into its place
    assert cursor.step([7, 9], current=2, direction=+1) == 9
    assert cursor.step([7, 9], current=9, direction=+1) == 7  # past the least severe: round to the most severe
    assert cursor.step([7, 9], current=7, direction=-1) == 9  # and back the other way
    assert cursor.step([7, 9], current=9, direction=-1) == 7
    assert FlaggedCursor().step(queue, current=0, direction=-1) == 9  # back from a fresh start: the least severe
    assert cursor.step([], current=7, direction=+1) is None
    assert cursor.step([4], current=4, direction=+1) == 4


def test_the_stretch_to_accept_leaves_out_flagged_decided_and_annotated_frames(tmp_path):
    from annotations.store import SequenceFacts, Workspace
    from app.ui.actions import frame_span, review_queue, stretch_frames

    facts = SequenceFacts(path="/data/run.dcm", frames=8, height=256, width=256, pixel_spacing_mm=None,
                          spacing_source=None, frame_time_ms=66.7, frame_keys=tuple(f"k{i}" for i in range(8)))
    with Workspace.open(tmp_path / "ws", create=True) as workspace:
        workspace.import_readings("c", facts, {}, {}, a_dir="/a", b_dir="/b", annotator_a="dr_a", annotator_b="dr_b")
        box = Box.from_center(100, 100, 12)
        workspace.decide("c", 0, "rev", "draw", box=box)
        workspace.store_proposals("c", "siamese-test", [(f, box, 0.97, ()) for f in (1, 2, 3, 5, 6)]
                                  + [(4, box, 0.3, ("low_confidence",))])
        workspace.decide("c", 6, "rev", "accept_proposal")
        states = workspace.frame_states("c")
    assert stretch_frames(states, 0, 7) == [1, 2, 3, 5]
    assert stretch_frames(states, 2, 4) == [2, 3]
    assert frame_span([1, 2, 3, 5, 9, 10]) == "1-3, 5, 9-10"
    assert review_queue(states)[0] == 4  # the tracker's doubt first, then the frames nobody read


def test_handle_drags_move_and_resize():
    box = Box(10, 20, 30, 40)
    assert _edited_box(box, 4, (20, 30), (25, 28)) == Box(15, 18, 35, 38)  # centre: move
    assert _edited_box(box, 2, (30, 40), (36, 45)) == Box(10, 20, 36, 45)  # bottom-right corner
    assert _edited_box(box, 0, (10, 20), (40, 50)) == Box(30, 40, 40, 50)  # dragged past the opposite corner


def test_inset_is_magnified_around_the_tip():
    frame = np.zeros((256, 256), dtype=np.uint8)
    frame[100:110, 100:110] = 255
    inset = render_inset(frame, {"final": Box(100, 100, 110, 110)}, Box(100, 100, 110, 110), size=240)
    assert inset.shape == (240, 240 + 6 + 240, 3)  # the crop, a gap, the legend
    crop = inset[:, :240, 0]
    assert (crop > 200).mean() > 0.02  # the bright tip fills a good part of the magnified crop


def test_a_place_kept_in_the_browser_is_read_as_untrusted_input():
    from app.ui.camera_view import View
    from app.ui.place import Place

    view = View((300.0, 256.0, -700.0), (300.0, 256.0, 0.0), 0.7)
    kept = Place(case="case_000", frame=12, view=view, window=80.0, level=100.0, tracker="ncc")
    assert Place.from_json(kept.to_json()) == kept
    for text in (None, "", "not json", "[1, 2]", '{"frame": -3, "case": 7, "window": "wide", "tracker": ""}',
                 '{"frame": true, "view": {"position": [0, 0, 5], "look_at": [0, 0, 0], "fov": 0.7}}',
                 '{"view": {"position": [1, 2, -3], "look_at": [9, 2, 0], "fov": 0.7}}',
                 '{"view": {"position": [1e999, 2, -3], "look_at": [1, 2, 0], "fov": 0.7}}'):
        place = Place.from_json(text)
        assert (place.case, place.frame, place.view, place.window, place.tracker) == (None, 0, None, None, None), text


def test_a_view_kept_after_a_pan_comes_back_within_the_browsers_float_noise():
    from app.ui.camera_view import View

    # as a browser reported it after a right-button pan: look_at and position 5e-6 px apart
    panned = {"position": [186.27968078815437, 122.68567005781097, -233.61616205059707],
              "look_at": [186.27967577265952, 122.68566692312956, 0.0], "fov": 0.6981317007977318}
    view = View.from_dict(panned)
    assert view is not None and view.position == tuple(panned["position"])
    assert view.look_at[:2] == view.position[:2]  # straight on again
    assert View.from_dict({**panned, "look_at": [190.0, 122.7, 0.0]}) is None  # turned: not a straight view
