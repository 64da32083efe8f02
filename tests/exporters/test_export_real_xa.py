"""Real X-ray runs (read from ../shared/real-xa, never copied): their headers go through
the PS3.15 profile without trouble, and a de-identified export carries none of the
header values the profile removes. Skips where the samples are absent."""

from __future__ import annotations

import re

import pydicom
import pytest

from annotations.boxes import Box
from annotations.reconciled import FrameLabel, ReconciledCase
from annotations.sequence import open_sequence
from exporters import ExportOptions, export
from exporters.deidentify import identifying_values

pytestmark = pytest.mark.filterwarnings("ignore:Invalid value for VR")

SAMPLES = ["rubo_pci_guidewire_17f.dcm", "XA-MONO2-8-12x-catheter.dcm", "wg04_XA1_JPLL.dcm"]


def real_case(path) -> ReconciledCase:
    with open_sequence(path) as sequence:
        frames, height, width = len(sequence), sequence.height, sequence.width
        keys = [sequence.frame_key(i) for i in range(frames)]
        spacing, source, frame_time = sequence.pixel_spacing_mm, sequence.spacing_source, sequence.frame_time_ms
    labels = [FrameLabel(frame=i, status="unlabeled", box=None, visible=False, frame_key=keys[i], source="none")
              for i in range(frames)]
    labels[0] = FrameLabel(frame=0, status="confirmed", box=Box(100.0, 120.0, 112.0, 132.0), visible=True,
                           frame_key=keys[0], source="consensus")
    return ReconciledCase(name=path.stem, sequence_path=str(path), frames=frames, height=height, width=width,
                          pixel_spacing_mm=spacing, spacing_source=source, frame_time_ms=frame_time,
                          labels=tuple(labels), thresholds={"max_center_mm": 0.6})


@pytest.mark.parametrize("sample", SAMPLES)
def test_real_header_deidentified_export(real_xa_dir, tmp_path, sample):
    path = real_xa_dir / sample
    case = real_case(path)
    header = pydicom.dcmread(path, stop_before_pixels=True)
    values = identifying_values(header)
    assert values, "the profile changes something in every real header"
    result = export([case], tmp_path / "out", "got10k", ExportOptions(deidentify=True))
    assert len(list(result.path.rglob("*.png"))) == case.frames
    # Distinctive values (a letter and five characters, or a date/UID) must appear nowhere.
    distinctive = [v for v in values if (re.search(r"[A-Za-z]", v) and len(v) >= 5) or len(v) >= 8]
    for file in result.path.rglob("*"):
        if file.is_file():
            data = file.read_bytes()
            assert not [v for v in distinctive if v.encode() in data], file
    assert all(v not in str(p.relative_to(result.path)) for p in result.path.rglob("*") for v in distinctive)
