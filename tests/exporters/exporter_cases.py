"""Real cases for the exporter tests: a multi-frame XA DICOM written with pydicom that
carries made-up patient identifiers (also in its file name), and a reconciled view over
it with one frame in every state an exporter treats differently."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, generate_uid

from annotations.boxes import Box
from annotations.reconciled import FrameLabel, ReconciledCase

HEIGHT, WIDTH = 48, 64  # not square, so a swapped width and height shows

# Made-up identifiers, distinctive enough that a chance match is impossible.
PATIENT = {
    "PatientName": "Zyxwvut^Quentinius",
    "PatientID": "PID7734XQ",
    "PatientBirthDate": "19431207",
    "InstitutionName": "Saint Ophelia Marbleworth Hospital",
    "ReferringPhysicianName": "Grumbleton^Adalbertine",
    "PerformingPhysicianName": "Pemberwick^Ottokar",
    "OperatorsName": "Quillfeather^Ines",
}
IDENTIFYING_STRINGS = (
    "Zyxwvut", "Quentinius", "PID7734XQ", "19431207", "Ophelia", "Marbleworth",
    "Grumbleton", "Adalbertine", "Pemberwick", "Ottokar", "Quillfeather",
)
XA_SOP_CLASS = "1.2.840.10008.5.1.4.1.1.12.1"


def write_xa_dicom(path: Path, frames: np.ndarray, patient: dict, spacing_mm: float = 0.25, frame_time_ms: float = 66.7) -> Path:
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = XA_SOP_CLASS
    meta.MediaStorageSOPInstanceUID = generate_uid()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID = XA_SOP_CLASS
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = generate_uid()
    ds.SeriesInstanceUID = generate_uid()
    ds.Modality = "XA"
    ds.StudyDate = "20240611"
    ds.SeriesDescription = f"run of {patient.get('PatientName', 'someone')}"
    for keyword, value in patient.items():
        setattr(ds, keyword, value)
    count, rows, columns = frames.shape
    ds.NumberOfFrames = count
    ds.Rows, ds.Columns = rows, columns
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated = ds.BitsStored = 8
    ds.HighBit = 7
    ds.PixelRepresentation = 0
    ds.ImagerPixelSpacing = [spacing_mm, spacing_mm]
    ds.FrameTime = frame_time_ms
    ds.PixelData = frames.astype(np.uint8).tobytes()
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.save_as(path, enforce_file_format=True)
    return path


def frames_for(seed: int, count: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(count, HEIGHT, WIDTH), dtype=np.uint8)


# One frame per treatment: trusted boxes, trusted absence, untrusted box, untrusted nothing.
def standard_labels(key_prefix: str) -> tuple[FrameLabel, ...]:
    def label(frame, status, box, visible=True, source="consensus", reviewer=None, reason=None, flags=()):
        return FrameLabel(frame=frame, status=status, box=box, visible=visible, frame_key=f"{key_prefix}:{frame}",
                          source=source, reviewer=reviewer, reason=reason, flags=flags)

    return (
        label(0, "confirmed", Box(10.25, 12.5, 22.75, 24.0)),
        label(1, "adjudicated", Box(30.0, 20.0, 42.5, 31.25), source="annotator_b", reviewer="Pemberwick",
              reason="B is right; Zyxwvut moved", flags=("disagreement",)),
        label(2, "confirmed_absent", None, visible=False, source="none"),
        label(3, "single_a", Box(5.0, 6.0, 17.0, 18.0), source="annotator_a", flags=("single_reader",)),
        label(4, "disagreement", None, visible=False, source="none", flags=("disagreement",)),
        label(5, "second_reader", Box(50.0, 30.0, 62.0, 42.0), source="annotator_a", reviewer="Ruthven"),
        label(6, "unlabeled", None, visible=False, source="none", flags=("no_reader",)),
    )


TRUSTED_BOX_FRAMES = (0, 1, 5)
TRUSTED_ABSENT_FRAMES = (2,)
UNTRUSTED_BOX_FRAMES = (3,)
UNTRUSTED_EMPTY_FRAMES = (4, 6)
FRAMES = 7


def make_case(folder: Path, name: str, patient: dict, seed: int = 0) -> ReconciledCase:
    source = write_xa_dicom(folder / f"{patient['PatientID']}_run.dcm", frames_for(seed, FRAMES), patient)
    return ReconciledCase(
        name=name,
        sequence_path=str(source),
        frames=FRAMES,
        height=HEIGHT,
        width=WIDTH,
        pixel_spacing_mm=0.25,
        spacing_source="ImagerPixelSpacing",
        frame_time_ms=66.7,
        labels=standard_labels(f"1.2.3.{seed}"),
        thresholds={"max_center_mm": 0.6, "min_iou": 0.3},
    )


def other_patient(number: int) -> dict:
    return {**PATIENT, "PatientName": f"Other^Person{number}", "PatientID": f"OTHER{number:04d}"}
