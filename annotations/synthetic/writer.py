"""Synthetic cases on disk, laid out as a real annotation job would be.

``OUT/case_NNN/``: ``run.dcm`` (multi-frame XA Image Storage with calibration and made-up
identifiers, stored as the run's detector stores it: 8 bits already windowed, or 10-16
bits with a VOI window, MONOCHROME2 or MONOCHROME1; tiptrack's reader shows the case's
frames), ``frames/frame_0000.png`` (what a LabelMe user opens), ``annotator_a/`` and
``annotator_b/`` (LabelMe files written by labelme itself), and ``ground_truth.json``
(the true boxes, visibility, look-alikes, families). A case appears whole or not at
all: it is written into a temporary folder beside its destination and renamed.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pydicom
from pydicom.dataset import FileDataset, FileMetaDataset
from pydicom.uid import ExplicitVRLittleEndian, XRayAngiographicImageStorage, generate_uid

from annotations.atomic import write_json_atomic
from annotations.labelme_io import rectangle_shape, write_labelme_file
from annotations.synthetic.annotators import AnnotatorReadings, simulate_annotators
from annotations.synthetic.families import FamilyChoice, check_choices, describe_choice
from annotations.synthetic.generator import LOOKS, SyntheticCase, generate_case

TIP_LABEL = "tip"
_UID_ROOT = "1.2.826.0.1.3680043.8.498."  # pydicom's root, for made-up studies


def _uid(case: SyntheticCase, what: str) -> str:
    return generate_uid(_UID_ROOT, entropy_srcs=["tiptrack-synthetic", str(case.seed), what])


def frame_name(frame: int) -> str:
    return f"frame_{frame:04d}"


def dicom_dataset(case: SyntheticCase) -> FileDataset:
    """The run as XA Image Storage: what an angiography system would have exported."""
    magnification = float(case.acquisition.get("magnification", 1.2))
    patient = case.patient
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = _uid(case, "instance")
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.ImplementationClassUID = _UID_ROOT + "1"
    ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID = XRayAngiographicImageStorage
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = _uid(case, "study")
    ds.SeriesInstanceUID = _uid(case, "series")
    ds.FrameOfReferenceUID = _uid(case, "frame-of-reference")
    ds.Modality = "XA"
    ds.ImageType = ["DERIVED" if case.look == "dsa" else "ORIGINAL", "PRIMARY", "SINGLE PLANE"]
    ds.Manufacturer = "tiptrack synthetic"
    ds.ManufacturerModelName = "coronary-run-simulator"
    ds.SeriesDescription = f"synthetic coronary run ({case.look}, {case.target})"
    ds.SeriesNumber = 1
    ds.InstanceNumber = 1
    for keyword in ("PatientName", "PatientID", "PatientBirthDate", "PatientSex", "InstitutionName",
                    "InstitutionAddress", "ReferringPhysicianName", "PerformingPhysicianName",
                    "OperatorsName", "AccessionNumber", "StudyID", "StudyDate", "StudyTime",
                    "StationName", "DeviceSerialNumber"):
        setattr(ds, keyword, patient[keyword])
    ds.SeriesDate = ds.ContentDate = ds.AcquisitionDate = patient["StudyDate"]
    ds.SeriesTime = ds.ContentTime = ds.AcquisitionTime = patient["StudyTime"]
    ds.StudyDescription = "Coronary angiography and PCI"
    ds.BodyPartExamined = "HEART"
    # Calibration: the detector's pixel pitch, and the magnification that maps it to the
    # plane of the heart (ImagerPixelSpacing / factor = pixel_spacing_mm).
    imager_spacing = case.pixel_spacing_mm * magnification
    ds.ImagerPixelSpacing = [f"{imager_spacing:.6f}", f"{imager_spacing:.6f}"]
    ds.EstimatedRadiographicMagnificationFactor = f"{magnification:.6f}"
    ds.DistanceSourceToDetector = f"{case.acquisition.get('source_to_detector_mm', 1100.0):.1f}"
    ds.DistanceSourceToPatient = f"{case.acquisition.get('source_to_detector_mm', 1100.0) / magnification:.1f}"
    ds.PositionerMotion = "STATIC"
    ds.PositionerPrimaryAngle = f"{case.acquisition.get('primary_angle', 0.0):.1f}"
    ds.PositionerSecondaryAngle = f"{case.acquisition.get('secondary_angle', 0.0):.1f}"
    ds.KVP = f"{case.acquisition.get('kvp', 80.0):.0f}"
    ds.RadiationSetting = "GR" if case.look == "fluoro" else "SC"
    frames, rows, columns = case.frames.shape
    ds.NumberOfFrames = frames
    ds.FrameTime = f"{case.frame_time_ms:.4f}"
    ds.CineRate = int(round(1000.0 / case.frame_time_ms))
    ds.RecommendedDisplayFrameRate = ds.CineRate
    ds.FrameIncrementPointer = pydicom.tag.Tag("FrameTime")
    ds.Rows, ds.Columns = rows, columns
    ds.SamplesPerPixel = 1
    stored = case.stored
    pixels = case.frames if stored is None else stored.pixels
    bits = 8 if stored is None else stored.bits
    ds.PhotometricInterpretation = "MONOCHROME2" if stored is None else stored.photometric
    ds.BitsAllocated = 8 if bits <= 8 else 16
    ds.BitsStored = bits
    ds.HighBit = bits - 1
    ds.PixelRepresentation = 0
    ds.PixelIntensityRelationship = "LIN"
    if stored is not None and stored.window_center is not None:
        ds.WindowCenter, ds.WindowWidth = f"{stored.window_center:.2f}", f"{stored.window_width:.2f}"
        ds.VOILUTFunction = "LINEAR_EXACT"
    else:
        ds.WindowCenter, ds.WindowWidth = "128", "256"
    if stored is not None and stored.jpeg_quality:
        # The frames went through a JPEG export (decoded again here): say so, as DICOM asks.
        ds.LossyImageCompression = "01"
        ds.LossyImageCompressionMethod = "ISO_10918_1"
    else:
        ds.LossyImageCompression = "00"
    ds.PixelData = np.ascontiguousarray(pixels, dtype=np.uint8 if bits <= 8 else "<u2").tobytes()
    return ds


def _write_annotator(folder: Path, case: SyntheticCase, reading: AnnotatorReadings) -> None:
    """One LabelMe file per frame; a missed frame has no file or a file without a tip shape."""
    folder.mkdir(parents=True, exist_ok=True)
    height, width = case.frames.shape[1:]
    for frame in range(len(case.frames)):
        if reading.missed.get(frame) == "no_file":
            continue
        shapes = [rectangle_shape(reading.boxes[frame], TIP_LABEL)] if frame in reading.boxes else []
        write_labelme_file(folder / f"{frame_name(frame)}.json", image_path=f"../frames/{frame_name(frame)}.png",
                           height=int(height), width=int(width), shapes=shapes)


def ground_truth(case: SyntheticCase, events) -> dict:
    return {
        "name": case.name, "seed": case.seed, "look": case.look, "target": case.target,
        "families": dict(case.families),
        "frames": int(len(case.frames)), "height": case.size, "width": case.size,
        "pixel_spacing_mm": case.pixel_spacing_mm, "frame_time_ms": case.frame_time_ms,
        "boxes": [box.as_list(3) for box in case.boxes],
        "visible": [bool(v) for v in case.visible],
        "hidden_reasons": list(case.hidden_reasons),
        "look_alike_kinds": list(case.look_alike_kinds),
        "look_alikes": [] if case.look_alikes is None else np.round(case.look_alikes, 2).tolist(),
        "annotator_events": [event.as_dict() for event in events],
        "acquisition": case.acquisition,
    }


def write_case(case: SyntheticCase, out_dir: str | os.PathLike, annotator_seed: int | None = None,
               replace: bool = False) -> Path:
    """Write one case to ``out_dir``, atomically; an existing folder is kept unless ``replace``."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not replace:
        raise FileExistsError(f"{out_dir} already exists")
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    readings, events = simulate_annotators(case, case.seed if annotator_seed is None else annotator_seed)
    work = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        dicom_dataset(case).save_as(work / "run.dcm", enforce_file_format=True)
        frames_dir = work / "frames"
        frames_dir.mkdir()
        for frame, image in enumerate(case.frames):
            cv2.imwrite(str(frames_dir / f"{frame_name(frame)}.png"), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        for name, reading in readings.items():
            _write_annotator(work / f"annotator_{name}", case, reading)
        write_json_atomic(work / "ground_truth.json", ground_truth(case, events))
        if out_dir.exists():
            # Swap in the finished case first, then drop the old one.
            old = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=out_dir.parent))
            os.replace(out_dir, old / "case")
            os.replace(work, out_dir)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(work, out_dir)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return out_dir


def case_seeds(seed: int, cases: int) -> list[int]:
    """Distinct per-case seeds derived from the dataset seed."""
    state = np.random.SeedSequence([int(seed), 0xDA7A]).generate_state(cases, dtype=np.uint32)
    return [int(value) for value in state]


def generate_dataset(out: str | os.PathLike, cases: int, frames: int, seed: int, size: int = 512,
                     look: str = "mixed", progress=None, families: dict[str, FamilyChoice] | None = None,
                     cycle: tuple[str, ...] = ("look", "target")) -> dict:
    """``cases`` cases in ``out/case_000``, ... and an index ``out/dataset.json``.

    ``look`` is "dsa", "fluoro" or "mixed". ``families`` pins, restricts or excludes family values
    for every case (families.py). Each family named in ``cycle`` takes its allowed values in turn,
    case by case, so that even a few cases show every look and every target; the other families
    are drawn. ``progress(index, case_dir, case)`` is called after each case is written.
    """
    if look not in LOOKS + ("mixed",):
        raise ValueError(f"look must be one of {LOOKS + ('mixed',)}, got {look!r}")
    choices = dict(families or {})
    if look != "mixed":
        if choices.get("look", look) != look:
            raise ValueError(f"look={look!r} contradicts families['look']={choices['look']!r}")
        choices["look"] = look
    allowed = check_choices(choices)
    unknown = [name for name in cycle if name not in allowed]
    if unknown:
        raise ValueError(f"cannot cycle unknown families {', '.join(unknown)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    entries = []
    for index, case_seed in enumerate(case_seeds(seed, cases)):
        case_choices = dict(choices)
        for name in cycle:
            values = allowed[name]
            if len(values) > 1:
                case_choices[name] = values[index % len(values)]
        case = generate_case(case_seed, frames=frames, size=size, families=case_choices)
        case.name = f"case_{index:03d}"
        case_dir = out / case.name
        write_case(case, case_dir, replace=True)
        entries.append({"name": case.name, "seed": case_seed, "look": case.look, "target": case.target,
                        "frames": frames, "size": size, "pixel_spacing_mm": case.pixel_spacing_mm,
                        "frame_time_ms": case.frame_time_ms, "families": dict(case.families), "path": case.name})
        if progress is not None:
            progress(index, case_dir, case)
    index = {"seed": int(seed), "cases": entries, "generator": "tiptrack synthetic",
             "families": {name: describe_choice(choice) for name, choice in choices.items()},
             "cycle": list(cycle)}
    write_json_atomic(out / "dataset.json", index)
    return index
