"""DICOM sources: multi-frame files in several encodings and bit depths, folders of
single-frame files, calibration, frame time, display mapping, keys, cache bound."""

from __future__ import annotations

import random

import numpy as np
import pydicom
import pytest
from pydicom.dataset import Dataset
from pydicom.pixels import get_encoder
from pydicom.uid import JPEG2000Lossless, JPEGLSLossless, RLELossless

from annotations.errors import BadInputError
from annotations.sequence import open_sequence
from sequence_samples import SecondaryCaptureImageStorage, ramp_frames, write_dicom, write_dicom_folder


def test_uncompressed_8_bit_multiframe_passes_through(tmp_path):
    frames = ramp_frames(6, 32, 48, 255)
    path = write_dicom(tmp_path / "run.dcm", frames, FrameTime=66.7, ImagerPixelSpacing=[0.25, 0.25])
    with open_sequence(path) as sequence:
        assert sequence.kind == "dicom"
        assert (len(sequence), sequence.height, sequence.width) == (6, 32, 48)
        for index in range(6):
            np.testing.assert_array_equal(sequence.raw_frame(index), frames[index])
            display = sequence.frame(index)
            assert display.dtype == np.uint8
            np.testing.assert_array_equal(display, frames[index])
        assert sequence.info() == {
            "frames": 6, "height": 32, "width": 48, "bits_stored": 8, "modality": "XA",
            "pixel_spacing_mm": 0.25, "spacing_source": "ImagerPixelSpacing", "frame_time_ms": 66.7,
        }


def test_12_bit_with_window_maps_through_the_file_window(tmp_path):
    frames = ramp_frames(4, 40, 40, 4095)
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=12, WindowCenter=[1000, 2000], WindowWidth=[500, 4000])
    with open_sequence(path) as sequence:
        assert sequence.bits_stored == 12
        raw = sequence.raw_frame(2)
        assert raw.dtype == np.uint16
        np.testing.assert_array_equal(raw, frames[2])
        display = sequence.frame(2)
        # The first window (centre 1000, width 500) applies: below 750 black, above 1250 white.
        assert np.all(display[raw <= 749] == 0)
        assert np.all(display[raw >= 1251] == 255)
        inside = (raw > 800) & (raw < 1200)
        expected = ((raw[inside] - 999.5) / 499.0 + 0.5) * 255
        np.testing.assert_allclose(display[inside], expected, atol=1.0)


def test_rescale_slope_and_intercept_apply_before_the_window(tmp_path):
    frames = ramp_frames(2, 16, 16, 1000)
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=10, RescaleSlope=2, RescaleIntercept=-100,
                       WindowCenter=900, WindowWidth=1801)
    with open_sequence(path) as sequence:
        raw = sequence.raw_frame(0).astype(float)
        expected = np.clip(((raw * 2 - 100) - 899.5) / 1800 + 0.5, 0, 1) * 255
        np.testing.assert_allclose(sequence.frame(0), expected, atol=1.0)


def test_16_bit_without_window_gets_a_robust_percentile_window(tmp_path):
    frames = ramp_frames(8, 64, 64, 3000)
    frames[:, 0, 0] = 65535  # one hot pixel must not squash the contrast
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=16)
    with open_sequence(path) as sequence:
        display = sequence.frame(3)
        assert display.min() == 0 and display.max() == 255
        assert display.std() > 40
        assert len(np.unique(display)) > 100


def test_monochrome1_is_inverted_for_display_only(tmp_path):
    frames = ramp_frames(3, 20, 20, 255)
    path = write_dicom(tmp_path / "run.dcm", frames, photometric="MONOCHROME1")
    with open_sequence(path) as sequence:
        np.testing.assert_array_equal(sequence.raw_frame(1), frames[1])
        np.testing.assert_array_equal(sequence.frame(1), 255 - frames[1])


def test_monochrome1_12_bit_is_windowed_then_inverted(tmp_path):
    frames = ramp_frames(2, 20, 20, 4095)
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=12, photometric="MONOCHROME1",
                       WindowCenter=2048, WindowWidth=4096)
    with open_sequence(path) as sequence:
        raw = sequence.raw_frame(0).astype(float)
        expected = 255 - np.clip((raw - 2047.5) / 4095 + 0.5, 0, 1) * 255
        np.testing.assert_allclose(sequence.frame(0), expected, atol=1.0)


@pytest.mark.parametrize("bits_stored, maximum", [(8, 255), (12, 4095), (16, 60000)])
def test_rle_compressed_multiframe_decodes_losslessly(tmp_path, bits_stored, maximum):
    frames = ramp_frames(5, 24, 30, maximum)
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=bits_stored, transfer_syntax=RLELossless)
    assert pydicom.dcmread(path, stop_before_pixels=True).file_meta.TransferSyntaxUID == RLELossless
    with open_sequence(path) as sequence:
        assert len(sequence) == 5
        for index in (4, 0, 2):
            np.testing.assert_array_equal(sequence.raw_frame(index), frames[index])


@pytest.mark.parametrize("syntax", [JPEG2000Lossless, JPEGLSLossless], ids=["jpeg2000", "jpegls"])
def test_lossless_jpeg_family_multiframe(tmp_path, syntax):
    if not get_encoder(syntax).is_available:
        pytest.skip(f"no encoder installed for {syntax.name}, so no such file can be written here")
    frames = ramp_frames(3, 32, 32, 4095)
    path = write_dicom(tmp_path / "run.dcm", frames, bits_stored=12, transfer_syntax=syntax)
    with open_sequence(path) as sequence:
        for index in range(3):
            np.testing.assert_array_equal(sequence.raw_frame(index), frames[index])
        assert sequence.frame(1).std() > 10


def test_single_frame_secondary_capture(tmp_path):
    frames = ramp_frames(1, 30, 20, 1023)
    path = write_dicom(tmp_path / "sc.dcm", frames, bits_stored=10, sop_class=SecondaryCaptureImageStorage,
                       multi_frame=False, PixelSpacing=[0.3, 0.3])
    with open_sequence(path) as sequence:
        assert (len(sequence), sequence.height, sequence.width, sequence.bits_stored) == (1, 30, 20, 10)
        assert (sequence.pixel_spacing_mm, sequence.spacing_source) == (0.3, "PixelSpacing")
        np.testing.assert_array_equal(sequence.raw_frame(0), frames[0])


def test_rf_modality_is_reported(tmp_path):
    path = write_dicom(tmp_path / "rf.dcm", ramp_frames(2, 8, 8, 255), modality="RF")
    with open_sequence(path) as sequence:
        assert sequence.info()["modality"] == "RF"


@pytest.mark.parametrize(
    "tags, spacing, source",
    [
        ({"ImagerPixelSpacing": [0.3, 0.3], "EstimatedRadiographicMagnificationFactor": 1.5, "PixelSpacing": [0.9, 0.9]},
         0.2, "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"),
        ({"ImagerPixelSpacing": [0.3, 0.3], "PixelSpacing": [0.9, 0.9]}, 0.3, "ImagerPixelSpacing"),
        ({"PixelSpacing": [0.9, 0.9]}, 0.9, "PixelSpacing"),
        ({"ImagerPixelSpacing": [0, 0], "PixelSpacing": [0.5, 0.5]}, 0.5, "PixelSpacing"),
        ({}, None, None),
    ],
)
def test_spacing_precedence(tmp_path, tags, spacing, source):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(2, 8, 8, 255), **tags)
    with open_sequence(path) as sequence:
        assert sequence.spacing_source == source
        assert sequence.pixel_spacing_mm == (None if spacing is None else pytest.approx(spacing))


def test_user_spacing_only_where_the_file_has_none(tmp_path):
    bare = write_dicom(tmp_path / "bare.dcm", ramp_frames(2, 8, 8, 255))
    calibrated = write_dicom(tmp_path / "cal.dcm", ramp_frames(2, 8, 8, 255), PixelSpacing=[0.4, 0.4])
    with open_sequence(bare, pixel_spacing_mm=0.25) as sequence:
        assert (sequence.pixel_spacing_mm, sequence.spacing_source) == (0.25, "--pixel-spacing-mm")
    with open_sequence(calibrated, pixel_spacing_mm=0.25) as sequence:
        assert (sequence.pixel_spacing_mm, sequence.spacing_source) == (0.4, "PixelSpacing")


def test_spacing_and_window_from_functional_groups(tmp_path):
    measures = Dataset()
    measures.PixelSpacing = [0.2, 0.2]
    voi = Dataset()
    voi.WindowCenter = 100
    voi.WindowWidth = 201
    shared = Dataset()
    shared.PixelMeasuresSequence = [measures]
    shared.FrameVOILUTSequence = [voi]
    frames = ramp_frames(2, 16, 16, 1000)
    path = write_dicom(tmp_path / "enhanced.dcm", frames, bits_stored=10, SharedFunctionalGroupsSequence=[shared])
    with open_sequence(path) as sequence:
        assert (sequence.pixel_spacing_mm, sequence.spacing_source) == (0.2, "PixelSpacing")
        raw = sequence.raw_frame(0)
        assert np.all(sequence.frame(0)[raw >= 201] == 255)


@pytest.mark.parametrize(
    "tags, frame_time",
    [
        ({"FrameTime": 33.3, "CineRate": 10}, 33.3),
        ({"CineRate": 15}, 1000 / 15),
        ({"RecommendedDisplayFrameRate": 30}, 1000 / 30),
        ({"FrameTimeVector": [0, 60, 70, 80]}, 70.0),
        ({}, None),
    ],
)
def test_frame_time(tmp_path, tags, frame_time):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(4, 8, 8, 255), **tags)
    with open_sequence(path) as sequence:
        assert sequence.frame_time_ms == (None if frame_time is None else pytest.approx(frame_time))


def test_frame_keys_and_header(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(3, 8, 8, 255), SOPInstanceUID="1.2.3.4.5")
    with open_sequence(path) as sequence:
        assert [sequence.frame_key(i) for i in range(3)] == ["1.2.3.4.5:0", "1.2.3.4.5:1", "1.2.3.4.5:2"]
        header = sequence.header()
        assert "PixelData" not in header
        assert str(header.PatientName) == "Test^Patient"
        assert sequence.frame_names is None
        with pytest.raises(IndexError):
            sequence.frame_key(3)


def test_folder_of_single_frames_in_instance_number_order(tmp_path):
    frames = ramp_frames(7, 16, 24, 4095)
    order = list(range(7))
    random.Random(3).shuffle(order)
    uids = write_dicom_folder(tmp_path / "series", frames, order, bits_stored=12, ImagerPixelSpacing=[0.2, 0.2],
                              FrameTime=50)
    (tmp_path / "series" / "notes.txt").write_text("not a frame")
    with open_sequence(tmp_path / "series") as sequence:
        assert sequence.kind == "dicom_folder"
        assert (len(sequence), sequence.height, sequence.width, sequence.bits_stored) == (7, 16, 24, 12)
        for index in range(7):
            np.testing.assert_array_equal(sequence.raw_frame(index), frames[index])
            assert sequence.frame_key(index) == f"{uids[index]}:0"
        assert sequence.info()["pixel_spacing_mm"] == 0.2
        assert sequence.frame_time_ms == 50
        assert sequence.header().InstanceNumber == 1


def test_folder_where_two_files_claim_one_instance_number_is_refused(tmp_path):
    frames = ramp_frames(3, 16, 24, 4095)
    write_dicom_folder(tmp_path / "series", frames, [0, 1, 2], bits_stored=12)
    write_dicom(tmp_path / "series" / "IM9999.dcm", frames[1:2], multi_frame=False, InstanceNumber=2, bits_stored=12)
    with pytest.raises(BadInputError, match="InstanceNumber 2 is also that of IM\\d+.dcm: two files claim one frame") as error:
        open_sequence(tmp_path / "series")
    assert "IM9999.dcm" in str(error.value) and "IM0001.dcm" in str(error.value)


def test_cache_never_holds_more_than_its_bound(tmp_path):
    frames = ramp_frames(300, 16, 16, 255)
    path = write_dicom(tmp_path / "long.dcm", frames)
    with open_sequence(path, cache_frames=10) as sequence:
        assert sequence.cache_limit == 10
        for index in range(len(sequence)):
            np.testing.assert_array_equal(sequence.frame(index), frames[index])
            assert sequence.cached_frames <= 10
        for index in reversed(range(len(sequence))):
            sequence.raw_frame(index)
            assert sequence.cached_frames <= 10
        assert sequence.cached_frames == 10


def test_returned_frames_do_not_alias_the_cache(tmp_path):
    frames = ramp_frames(2, 8, 8, 255)
    with open_sequence(write_dicom(tmp_path / "run.dcm", frames)) as sequence:
        sequence.raw_frame(0)[:] = 0
        sequence.frame(0)[:] = 0
        np.testing.assert_array_equal(sequence.raw_frame(0), frames[0])
        np.testing.assert_array_equal(sequence.frame(0), frames[0])


def test_index_out_of_range(tmp_path):
    with open_sequence(write_dicom(tmp_path / "run.dcm", ramp_frames(3, 8, 8, 255))) as sequence:
        for index in (3, -1, 100):
            with pytest.raises(IndexError):
                sequence.frame(index)
            with pytest.raises(IndexError):
                sequence.raw_frame(index)


def test_rgb_secondary_capture_becomes_grey(tmp_path):
    colour = np.zeros((2, 8, 8, 3), dtype=np.uint8)
    colour[..., 0], colour[..., 1], colour[..., 2] = 200, 100, 50
    path = write_dicom(tmp_path / "rgb.dcm", colour, photometric="RGB", sop_class=SecondaryCaptureImageStorage,
                       modality="OT")
    with open_sequence(path) as sequence:
        assert sequence.raw_frame(1).shape == (8, 8)
        assert abs(int(sequence.frame(1)[0, 0]) - round(0.299 * 200 + 0.587 * 100 + 0.114 * 50)) <= 1


def test_palette_colour_is_looked_up_before_grey(tmp_path):
    indices = np.arange(64, dtype=np.uint8).reshape(1, 8, 8)
    reversed_table = bytes(range(255, -1, -1))
    palette = {}
    for colour in ("Red", "Green", "Blue"):
        palette[f"{colour}PaletteColorLookupTableDescriptor"] = [256, 0, 8]
        palette[f"{colour}PaletteColorLookupTableData"] = reversed_table
    path = write_dicom(tmp_path / "palette.dcm", indices, photometric="PALETTE COLOR", multi_frame=False,
                       sop_class=SecondaryCaptureImageStorage, modality="OT", **palette)
    with open_sequence(path) as sequence:
        np.testing.assert_array_equal(sequence.frame(0), 255 - indices[0])


def test_folder_of_dicom_files_without_extension(tmp_path):
    frames = ramp_frames(3, 8, 8, 255)
    folder = tmp_path / "pacs"
    for index in (2, 0, 1):
        write_dicom(folder / f"{9 - index:08d}", frames[index : index + 1], multi_frame=False, InstanceNumber=index + 1)
    (folder / "DICOMDIR").write_bytes(b"\0" * 128 + b"DICM")
    with open_sequence(folder) as sequence:
        assert sequence.kind == "dicom_folder" and len(sequence) == 3
        for index in range(3):
            np.testing.assert_array_equal(sequence.frame(index), frames[index])
