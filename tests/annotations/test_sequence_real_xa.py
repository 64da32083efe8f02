"""Every real sample of ../shared/real-xa opens, decodes and is calibrated as its README says.
Skips (with the reason) where the samples are absent."""

from __future__ import annotations

import numpy as np
import pydicom
import pytest

from annotations.sequence import open_sequence

# name, kind, frames (low, high), size, bits stored, transfer syntax, spacing mm, spacing source, frame time ms
MAGNIFIED = "ImagerPixelSpacing/EstimatedRadiographicMagnificationFactor"
SAMPLES = [
    ("rubo_pci_guidewire_17f.dcm", "dicom", (17, 17), 512, 8, "1.2.840.10008.1.2.4.50", None, None, 66.0),
    ("XA-MONO2-8-12x-catheter.dcm", "dicom", (12, 12), 512, 8, "1.2.840.10008.1.2.4.70", None, None, 33.0),
    ("vukicevic_phantom_IM6.dcm", "dicom", (8, 16), 512, 8, "1.2.840.10008.1.2.4.70",
     0.390625 / 1.30417, MAGNIFIED, 66.6667),
    ("wg04_XA1_JPLL.dcm", "dicom", (1, 1), 1024, 10, "1.2.840.10008.1.2.4.70", None, None, None),
    ("vukicevic_clinical/p0", "images", (37, 37), 512, 8, None, 0.308 / 1.4014, MAGNIFIED, None),
    ("vukicevic_clinical/p1", "images", (40, 40), 512, 8, None, 0.308 / 1.6139, MAGNIFIED, None),
]


@pytest.mark.parametrize("name, kind, frames, size, bits, syntax, spacing, source, frame_time", SAMPLES,
                         ids=[sample[0] for sample in SAMPLES])
def test_real_sample(real_xa_dir, name, kind, frames, size, bits, syntax, spacing, source, frame_time):
    path = real_xa_dir / name
    if syntax is not None:
        assert pydicom.dcmread(path, stop_before_pixels=True).file_meta.TransferSyntaxUID == syntax
    with open_sequence(path, cache_frames=8) as sequence:
        assert sequence.kind == kind
        assert frames[0] <= len(sequence) <= frames[1]
        assert (sequence.height, sequence.width, sequence.bits_stored) == (size, size, bits)
        info = sequence.info()
        assert info["modality"] == ("XA" if kind == "dicom" else None)
        assert info["spacing_source"] == source
        assert sequence.pixel_spacing_mm == (None if spacing is None else pytest.approx(spacing, rel=1e-6))
        assert sequence.frame_time_ms == (None if frame_time is None else pytest.approx(frame_time))
        keys = [sequence.frame_key(index) for index in range(len(sequence))]
        assert len(set(keys)) == len(keys)
        for index in range(len(sequence)):
            image = sequence.frame(index)
            assert image.dtype == np.uint8 and image.shape == (size, size)
            low, high = np.percentile(image, [1, 99])
            assert high - low > 50, f"frame {index} has almost no contrast"
            assert image.std() > 15
            assert sequence.cached_frames <= 8
        if kind == "dicom":
            assert "PixelData" not in sequence.header()


def test_ten_bit_sample_uses_its_full_display_range(real_xa_dir):
    with open_sequence(real_xa_dir / "wg04_XA1_JPLL.dcm") as sequence:
        raw = sequence.raw_frame(0)
        assert raw.dtype == np.uint16 and raw.max() > 255
        image = sequence.frame(0)
        assert image.min() == 0 and image.max() == 255
        # monotone mapping: brighter stored values never look darker
        order = np.argsort(raw.ravel(), kind="stable")
        assert np.all(np.diff(image.ravel()[order].astype(int)) >= 0)


def test_random_access_matches_sequential_decoding(real_xa_dir):
    with open_sequence(real_xa_dir / "rubo_pci_guidewire_17f.dcm", cache_frames=2) as sequence:
        sequential = [sequence.raw_frame(index) for index in range(len(sequence))]
        for index in (16, 3, 9, 0, 12):
            np.testing.assert_array_equal(sequence.raw_frame(index), sequential[index])
