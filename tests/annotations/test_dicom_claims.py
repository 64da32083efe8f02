"""DICOM headers whose claims disagree with their pixel data are refused with one line,
before any frame is decoded (real files written with pydicom)."""

from __future__ import annotations

import pytest
from pydicom import dcmread
from pydicom.uid import JPEG2000Lossless, RLELossless

from annotations.errors import BadInputError
from annotations.sequence import open_sequence
from annotations.sources.dicom import MAX_FRAME_BYTES
from app.cli import main
from sequence_samples import ramp_frames, write_dicom


def rewrite(path, **tags):
    ds = dcmread(path)
    for keyword, value in tags.items():
        setattr(ds, keyword, value)
    ds.save_as(path)
    return path


@pytest.mark.parametrize("transfer_syntax", [None, RLELossless, JPEG2000Lossless])
@pytest.mark.parametrize("declared", [0, 10, 31])
def test_a_frame_count_that_disagrees_with_the_data_is_refused(tmp_path, transfer_syntax, declared):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(30, 32, 32, 255), transfer_syntax=transfer_syntax)
    with open_sequence(path) as sequence:
        assert len(sequence) == 30  # the file as written is read whole
    rewrite(path, NumberOfFrames=declared)
    with pytest.raises(BadInputError) as raised:
        open_sequence(path)
    message = str(raised.value)
    assert ("30" in message and str(declared) in message) or "has 0 frames" in message, message
    assert str(path) in message


def test_a_size_that_disagrees_with_uncompressed_data_is_refused(tmp_path):
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(4, 32, 32, 255))
    rewrite(path, Rows=64)
    with pytest.raises(BadInputError, match="declares 4 frame\\(s\\) of 32x64"):
        open_sequence(path)


def test_a_huge_declared_frame_is_refused_before_decoding(tmp_path, capsys):
    """A few KB of RLE that claim 40000 x 40000 pixels: refused by the header check, never decoded."""
    path = write_dicom(tmp_path / "run.dcm", ramp_frames(1, 32, 32, 255), transfer_syntax=RLELossless)
    rewrite(path, Rows=40000, Columns=40000)
    assert path.stat().st_size < 8000
    assert main(["info", str(path), "--json", str(tmp_path / "info.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tiptrack: error: declares frames of 40000x40000 pixels")
    assert f"{MAX_FRAME_BYTES // 2**20} MiB" in err[0] and "Traceback" not in err[0]
    assert not (tmp_path / "info.json").exists()


def test_the_command_line_names_the_disagreement_in_one_line(tmp_path, capsys):
    path = rewrite(write_dicom(tmp_path / "run.dcm", ramp_frames(30, 16, 16, 255), transfer_syntax=RLELossless),
                   NumberOfFrames=10)
    assert main(["info", str(path), "--json", str(tmp_path / "info.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"tiptrack: error: declares 10 frame(s); its compressed pixel data holds 30 ({path})"]


@pytest.mark.parametrize("transfer_syntax", [RLELossless, JPEG2000Lossless])
def test_fragments_without_an_offset_table_are_counted_as_frames(tmp_path, transfer_syntax):
    from pydicom.encaps import encapsulate, generate_frames

    path = write_dicom(tmp_path / "run.dcm", ramp_frames(30, 32, 32, 255), transfer_syntax=transfer_syntax)
    ds = dcmread(path)
    ds.PixelData = encapsulate(list(generate_frames(ds.PixelData, number_of_frames=30)), has_bot=False)
    ds.save_as(path)
    with open_sequence(path) as sequence:
        assert len(sequence) == 30
    rewrite(path, NumberOfFrames=10)
    with pytest.raises(BadInputError, match="declares 10 frame\\(s\\); its compressed pixel data holds 30"):
        open_sequence(path)
