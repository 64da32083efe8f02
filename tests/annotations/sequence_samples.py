"""Real sample runs written to disk for the sequence tests: DICOM through pydicom,
images through Pillow, videos through cv2.VideoWriter."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import (
    ExplicitVRLittleEndian,
    SecondaryCaptureImageStorage,
    XRayAngiographicImageStorage,
    generate_uid,
)


def ramp_frames(frames: int, height: int, width: int, maximum: int, seed: int = 0) -> np.ndarray:
    """Frames with a moving bright square over a noisy ramp; frame i differs from frame j."""
    rng = np.random.default_rng(seed)
    rows = np.linspace(0, maximum * 0.6, height)[:, None]
    base = np.broadcast_to(rows, (height, width))
    stack = np.empty((frames, height, width), dtype=np.float64)
    for index in range(frames):
        image = base + rng.normal(0, maximum * 0.02, (height, width))
        top = (index * 3) % max(1, height - 8)
        image[top : top + 8, 4:12] = maximum
        stack[index] = image
    dtype = np.uint8 if maximum < 256 else np.uint16
    return np.clip(np.rint(stack), 0, maximum).astype(dtype)


def write_dicom(
    path: Path,
    frames: np.ndarray,
    *,
    bits_stored: int = 8,
    photometric: str = "MONOCHROME2",
    transfer_syntax: str | None = None,
    sop_class: str = XRayAngiographicImageStorage,
    modality: str = "XA",
    multi_frame: bool = True,
    **tags,
) -> Path:
    """A DICOM file of ``frames`` (N, H, W) with the given extra ``tags``; compressed if asked."""
    ds = Dataset()
    ds.file_meta = FileMetaDataset()
    ds.file_meta.MediaStorageSOPClassUID = sop_class
    ds.file_meta.MediaStorageSOPInstanceUID = tags.pop("SOPInstanceUID", None) or generate_uid()
    ds.file_meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds.SOPClassUID = sop_class
    ds.SOPInstanceUID = ds.file_meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = generate_uid()
    ds.SeriesInstanceUID = generate_uid()
    ds.Modality = modality
    ds.PatientName = "Test^Patient"
    ds.PatientID = "TEST-0001"
    array = frames if multi_frame else frames[0]
    ds.set_pixel_data(array, photometric_interpretation=photometric, bits_stored=bits_stored,
                      generate_instance_uid=False)
    if not multi_frame and "NumberOfFrames" in ds:
        del ds.NumberOfFrames
    for keyword, value in tags.items():
        setattr(ds, keyword, value)
    if transfer_syntax is not None:
        ds.compress(transfer_syntax)
    path.parent.mkdir(parents=True, exist_ok=True)
    ds.save_as(path, enforce_file_format=True)
    return path


def write_dicom_folder(folder: Path, frames: np.ndarray, order: list[int], **tags) -> list[str]:
    """One single-frame file per frame; file k holds frame order[k] with InstanceNumber order[k] + 1.
    Returns the SOPInstanceUIDs in frame order."""
    uids = [generate_uid() for _ in frames]
    for position, frame_index in enumerate(order):
        write_dicom(
            folder / f"IM{position:04d}.dcm",
            frames[frame_index : frame_index + 1],
            multi_frame=False,
            InstanceNumber=frame_index + 1,
            SOPInstanceUID=uids[frame_index],
            **tags,
        )
    return uids


def write_images(folder: Path, frames: np.ndarray, names: list[str]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for frame, name in zip(frames, names):
        Image.fromarray(frame).save(folder / name)


def write_video(path: Path, frames: np.ndarray, fourcc: str, fps: float = 15.0) -> Path:
    height, width = frames.shape[1:]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), fps, (width, height), True)
    assert writer.isOpened(), f"OpenCV cannot write {fourcc} to {path}"
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    writer.release()
    return path


__all__ = [
    "ramp_frames",
    "write_dicom",
    "write_dicom_folder",
    "write_images",
    "write_video",
    "SecondaryCaptureImageStorage",
]
