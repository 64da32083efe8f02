"""Every kind of bad input fails with a typed error that names the file and the problem."""

from __future__ import annotations

import numpy as np
import pytest
from pydicom import dcmread
from pydicom.encaps import encapsulate
from pydicom.uid import MPEG4HP41, RLELossless

from annotations.errors import BadInputError, UnsupportedEncodingError
from annotations.sequence import open_sequence
from sequence_samples import ramp_frames, write_dicom, write_dicom_folder, write_images


def fails(path, error=BadInputError, match=None, names=None, **options):
    with pytest.raises(error) as caught:
        open_sequence(path, **options)
    message = str(caught.value)
    assert str(names or path) in message, message
    if match:
        assert match in message, message
    return caught.value


def test_missing_path(tmp_path):
    fails(tmp_path / "nowhere.dcm", match="no such file")


def test_empty_folder(tmp_path):
    (tmp_path / "empty").mkdir()
    fails(tmp_path / "empty", match="empty")


def test_folder_without_usable_files(tmp_path):
    folder = tmp_path / "junk"
    folder.mkdir()
    (folder / "notes.txt").write_text("hello")
    (folder / "frame_0000.json").write_text("{}")
    (folder / "sub").mkdir()
    fails(folder, match="no DICOM or image files")


def test_truncated_uncompressed_dicom(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(10, 32, 32, 255))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - 4000])
    fails(path, match="frame 9")


def test_truncated_rle_dicom(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(10, 32, 32, 4095), bits_stored=12, transfer_syntax=RLELossless)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    fails(path)


def test_truncated_header(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(2, 8, 8, 255))
    path.write_bytes(path.read_bytes()[:300])
    fails(path)


@pytest.mark.parametrize("name", ["garbage.dcm", "garbage"])
def test_garbage_dicom(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8)))
    if name == "garbage":
        fails(path, match="unsupported file type")
    else:
        fails(path, match="not a DICOM file")


def test_garbage_after_the_dicom_marker(tmp_path):
    path = tmp_path / "bad.dcm"
    path.write_bytes(b"\0" * 128 + b"DICM" + bytes(range(256)) * 8)
    fails(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.dcm"
    path.write_bytes(b"")
    fails(path)


def test_dicom_without_pixel_data(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(1, 8, 8, 255))
    ds = dcmread(path)
    del ds.PixelData
    ds.save_as(path)
    fails(path, match="no pixel data")


def test_unsupported_transfer_syntax_is_named(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(1, 8, 8, 255))
    ds = dcmread(path)
    ds.file_meta.TransferSyntaxUID = MPEG4HP41
    ds.PixelData = encapsulate([b"\x00\x00\x01\xb3" + b"\x00" * 60])
    ds["PixelData"].VR = "OB"
    ds.save_as(path)
    error = fails(path, UnsupportedEncodingError, match="MPEG-4 AVC/H.264")
    assert "transfer syntax" in error.reason


def test_unreadable_video(tmp_path):
    path = tmp_path / "broken.mp4"
    path.write_bytes(b"this is not a video" * 100)
    fails(path, match="video")


def test_unsupported_extension(tmp_path):
    path = tmp_path / "scan.xyz"
    path.write_text("hello")
    fails(path, match=".xyz")


def test_single_image_is_not_a_sequence(tmp_path):
    write_images(tmp_path, ramp_frames(1, 8, 8, 255), ["one.png"])
    fails(tmp_path / "one.png", match="folder")


def test_mixed_frame_sizes_in_an_image_folder(tmp_path):
    folder = tmp_path / "frames"
    write_images(folder, ramp_frames(3, 16, 16, 255), ["f1.png", "f2.png", "f3.png"])
    write_images(folder, ramp_frames(1, 16, 20, 255), ["f4.png"])
    fails(folder, match="differs", names=folder / "f4.png")


def test_mixed_frame_sizes_in_a_dicom_folder(tmp_path):
    folder = tmp_path / "series"
    write_dicom_folder(folder, ramp_frames(2, 16, 16, 255), [0, 1])
    write_dicom(folder / "odd.dcm", ramp_frames(1, 8, 16, 255), multi_frame=False, InstanceNumber=3)
    fails(folder, match="differs", names=folder / "odd.dcm")


def test_corrupt_image_in_a_folder(tmp_path):
    folder = tmp_path / "frames"
    write_images(folder, ramp_frames(2, 16, 16, 255), ["f1.png", "f2.png"])
    (folder / "f3.png").write_bytes(b"not a png at all")
    fails(folder, names=folder / "f3.png")


def test_image_whose_header_claims_an_enormous_size(tmp_path, monkeypatch):
    import struct
    import zlib

    import PIL.Image

    # PIL's own limit; importing labelme's LabelFile (other tests do) switches it off for the process.
    monkeypatch.setattr(PIL.Image, "MAX_IMAGE_PIXELS", 89_478_485)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    # A 20000 x 20000 PNG header over a few bytes of data: PIL refuses it as a decompression bomb.
    header = chunk(b"IHDR", struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0))
    png = b"\x89PNG\r\n\x1a\n" + header + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")
    folder = tmp_path / "frames"
    folder.mkdir()
    for frame in range(2):
        (folder / f"frame_{frame:04d}.png").write_bytes(png)
    fails(folder, names=folder / "frame_0000.png", match="cannot read image")


def test_garbage_file_in_a_dicom_folder(tmp_path):
    folder = tmp_path / "series"
    write_dicom_folder(folder, ramp_frames(2, 16, 16, 255), [1, 0])
    (folder / "IM9999.dcm").write_bytes(b"garbage" * 50)
    fails(folder, match="not a DICOM file", names=folder / "IM9999.dcm")


def test_multiframe_file_in_a_dicom_folder(tmp_path):
    folder = tmp_path / "series"
    write_dicom_folder(folder, ramp_frames(2, 16, 16, 255), [1, 0])
    write_dicom(folder / "cine.dcm", ramp_frames(3, 16, 16, 255))
    fails(folder, match="multi-frame", names=folder / "cine.dcm")


def test_dicom_and_images_mixed_in_a_folder(tmp_path):
    write_images(tmp_path, ramp_frames(1, 8, 8, 255), ["f.png"])
    write_dicom(tmp_path / "run.dcm", ramp_frames(1, 8, 8, 255))
    fails(tmp_path, match="both")


@pytest.mark.parametrize("spacing", [0, -0.2, float("nan"), "wide"])
def test_bad_user_spacing(tmp_path, spacing):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(1, 8, 8, 255))
    fails(path, match="pixel spacing", names="--pixel-spacing-mm", pixel_spacing_mm=spacing)


def test_malformed_frame_count(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(2, 8, 8, 255))
    ds = dcmread(path)
    ds["NumberOfFrames"].VR = "LO"
    ds.NumberOfFrames = "many"
    ds.save_as(path)
    fails(path, match="malformed")
