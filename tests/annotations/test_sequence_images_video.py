"""Image folders (natural order, colour to grey, 16-bit, calibration sidecar) and videos."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from annotations.sequence import open_sequence
from sequence_samples import ramp_frames, write_images, write_video


def test_png_folder_in_natural_order(tmp_path):
    frames = ramp_frames(12, 20, 30, 255)
    names = [f"frame_{index}.png" for index in range(12)]
    write_images(tmp_path / "frames", frames, names)
    (tmp_path / "frames" / "frame_3.json").write_text("{}")  # a LabelMe file beside the PNGs is no frame
    with open_sequence(tmp_path / "frames") as sequence:
        assert sequence.kind == "images"
        assert sequence.frame_names == names  # frame_2 before frame_10
        assert [sequence.frame_key(i) for i in range(12)] == names
        for index in range(12):
            np.testing.assert_array_equal(sequence.frame(index), frames[index])
        assert sequence.info() == {
            "frames": 12, "height": 20, "width": 30, "bits_stored": 8, "modality": None,
            "pixel_spacing_mm": None, "spacing_source": None, "frame_time_ms": None,
        }
        assert sequence.header() is None


def test_colour_images_become_grey(tmp_path):
    folder = tmp_path / "rgb"
    folder.mkdir()
    colour = np.zeros((10, 10, 3), dtype=np.uint8)
    colour[..., 0], colour[..., 1], colour[..., 2] = 200, 100, 50
    for name in ("a.png", "b.bmp", "c.tif"):
        Image.fromarray(colour).save(folder / name)
    with open_sequence(folder) as sequence:
        assert len(sequence) == 3
        for index in range(3):
            grey = sequence.frame(index)
            assert grey.shape == (10, 10) and grey.dtype == np.uint8
            assert abs(int(grey[0, 0]) - round(0.299 * 200 + 0.587 * 100 + 0.114 * 50)) <= 1


def test_jpeg_folder(tmp_path):
    frames = ramp_frames(3, 32, 32, 255)
    write_images(tmp_path / "jpg", frames, ["IM_1.jpg", "IM_2.jpeg", "IM_10.JPG"])
    with open_sequence(tmp_path / "jpg") as sequence:
        assert sequence.frame_names == ["IM_1.jpg", "IM_2.jpeg", "IM_10.JPG"]
        assert np.abs(sequence.frame(2).astype(int) - frames[2]).mean() < 8


def test_16_bit_png_folder_is_windowed(tmp_path):
    frames = ramp_frames(4, 32, 32, 4000)
    write_images(tmp_path / "deep", frames, [f"f{index}.png" for index in range(4)])
    with open_sequence(tmp_path / "deep") as sequence:
        assert sequence.bits_stored == 16
        np.testing.assert_array_equal(sequence.raw_frame(1), frames[1])
        display = sequence.frame(1)
        assert display.dtype == np.uint8 and display.max() == 255 and display.std() > 40


def test_dicominfo_sidecar_calibrates_an_image_folder(tmp_path):
    write_images(tmp_path / "p0", ramp_frames(2, 8, 8, 255), ["IM0_01.jpg", "IM0_02.jpg"])
    (tmp_path / "p0" / "dicominfo.txt").write_text(
        "    EstimatedRadiographicMagnificationFactor: 1.4000\n"
        "                          ImagerPixelSpacing: [2x1 double]  =  [ 0.3080, 0.3080]\n"
        "                                   FrameTime: 66.6667\n"
    )
    with open_sequence(tmp_path / "p0", pixel_spacing_mm=0.5) as sequence:
        assert sequence.pixel_spacing_mm == pytest.approx(0.22)
        assert sequence.spacing_source == "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"
        assert sequence.frame_time_ms == pytest.approx(66.6667)


def test_user_spacing_for_an_image_folder(tmp_path):
    write_images(tmp_path / "f", ramp_frames(2, 8, 8, 255), ["1.png", "2.png"])
    with open_sequence(tmp_path / "f", pixel_spacing_mm=0.3) as sequence:
        assert sequence.info()["pixel_spacing_mm"] == 0.3
        assert sequence.info()["spacing_source"] == "--pixel-spacing-mm"


@pytest.mark.parametrize("name, fourcc", [("run.mp4", "mp4v"), ("run.avi", "MJPG"), ("run.mov", "mp4v")])
def test_video_frames_count_and_random_access(tmp_path, name, fourcc):
    count = 24
    levels = np.linspace(20, 230, count)
    frames = np.stack([np.full((48, 64), level, dtype=np.uint8) for level in levels])
    for index, frame in enumerate(frames):
        frame[8:16, index * 2 : index * 2 + 8] = 255 - frame[0, 0]
    path = write_video(tmp_path / name, frames, fourcc, fps=12.5)
    with open_sequence(path, cache_frames=4) as sequence:
        assert sequence.kind == "video"
        assert (len(sequence), sequence.height, sequence.width) == (count, 48, 64)
        assert sequence.frame_time_ms == pytest.approx(80.0)
        assert sequence.info()["bits_stored"] == 8 and sequence.info()["modality"] is None
        sequential = [sequence.frame(index) for index in range(count)]
        for index, frame in enumerate(sequential):
            assert frame.dtype == np.uint8 and frame.shape == (48, 64)
            assert abs(float(np.median(frame)) - levels[index]) < 6
        for index in (17, 3, 22, 0, 9, 23, 1):
            np.testing.assert_array_equal(sequence.frame(index), sequential[index])
            assert sequence.cached_frames <= 4
        assert sequence.frame_key(5) == f"{name}:5"
        with pytest.raises(IndexError):
            sequence.frame(count)
