"""A rendered run as one multi-frame XA DICOM file, written with pydicom.

Uncompressed (explicit VR little endian), RLE lossless, lossy JPEG baseline (8-bit frames
encoded by OpenCV's libjpeg and encapsulated, so the artefacts are the decoder's own) or lossy
JPEG 2000 (deeper data, through pydicom's encoder). Identifiers are fixed made-up values: a
held-out run describes no one.
"""

from __future__ import annotations

import cv2
import numpy as np
import pydicom
from pydicom.dataset import FileDataset, FileMetaDataset
from pydicom.encaps import encapsulate
from pydicom.uid import (JPEG2000, ExplicitVRLittleEndian, JPEGBaseline8Bit, RLELossless, XRayAngiographicImageStorage,
                         generate_uid)

from benchmarks.heldout_xa.render import RenderedRun

_UID_ROOT = "1.2.826.0.1.3680043.8.498."  # pydicom's root for generated UIDs


def _uid(run: RenderedRun, what: str) -> str:
    return generate_uid(_UID_ROOT, entropy_srcs=["heldout_xa", str(run.scene.seed), str(run.scene.size), what])


def dataset(run: RenderedRun, rng: np.random.Generator) -> FileDataset:
    scene, mapping = run.scene, run.mapping
    camera = scene.camera
    families = scene.families
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = XRayAngiographicImageStorage
    meta.MediaStorageSOPInstanceUID = _uid(run, "instance")
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.ImplementationClassUID = _UID_ROOT + "7"
    ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.SOPClassUID = XRayAngiographicImageStorage
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.StudyInstanceUID = _uid(run, "study")
    ds.SeriesInstanceUID = _uid(run, "series")
    ds.Modality = "XA"
    subtracted = families["mode"] == "dsa"
    ds.ImageType = ["DERIVED" if subtracted else "ORIGINAL", "PRIMARY", "SINGLE PLANE"]
    if subtracted:
        ds.RecommendedViewingMode = "SUB"
    ds.Manufacturer = "tiptrack held-out generator"
    ds.SeriesDescription = f"held-out synthetic {families['mode']} run"
    ds.PatientName = "HELDOUT^SYNTHETIC"
    ds.PatientID = f"HX{scene.seed % 100000:05d}"
    ds.StudyDate = ds.SeriesDate = ds.ContentDate = "20200101"
    ds.StudyTime = ds.SeriesTime = ds.ContentTime = "120000"
    ds.SeriesNumber = ds.InstanceNumber = 1
    ds.BodyPartExamined = "HEART"
    magnification = camera.magnification
    imager = scene.spacing_mm * magnification
    ds.ImagerPixelSpacing = [f"{imager:.6f}", f"{imager:.6f}"]
    ds.EstimatedRadiographicMagnificationFactor = f"{magnification:.6f}"
    ds.DistanceSourceToDetector = f"{camera.source_to_detector_mm:.1f}"
    ds.DistanceSourceToPatient = f"{camera.source_to_isocentre_mm:.1f}"
    ds.PositionerPrimaryAngle = f"{camera.primary_deg:.1f}"
    ds.PositionerSecondaryAngle = f"{camera.secondary_deg:.1f}"
    frames, rows, columns = run.stored.shape
    ds.NumberOfFrames = frames
    ds.FrameTime = f"{scene.frame_time_ms:.4f}"
    ds.CineRate = max(int(round(1000.0 / scene.frame_time_ms)), 1)
    ds.FrameIncrementPointer = pydicom.tag.Tag("FrameTime")
    ds.Rows, ds.Columns = rows, columns
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = mapping.photometric
    ds.BitsAllocated = 8 if mapping.bits == 8 else 16
    ds.BitsStored = mapping.bits
    ds.HighBit = mapping.bits - 1
    ds.PixelRepresentation = 0
    ds.PixelIntensityRelationship = "LOG" if families["mapping"] == "log" else "LIN"
    ds.WindowCenter = f"{mapping.window_center:.2f}"
    ds.WindowWidth = f"{mapping.window_width:.2f}"
    if mapping.voi_function != "LINEAR":
        ds.VOILUTFunction = mapping.voi_function
    if mapping.bits > 8 and (mapping.rescale_intercept != 0 or mapping.rescale_slope != 1):
        ds.RescaleIntercept = f"{mapping.rescale_intercept:.1f}"
        ds.RescaleSlope = f"{mapping.rescale_slope:.1f}"
        ds.RescaleType = "US"
    ds.BurnedInAnnotation = "YES" if families["text"] == "burnt_in" else "NO"
    _pixel_data(ds, run.stored, families["compression"], rng)
    return ds


def _pixel_data(ds: FileDataset, stored: np.ndarray, compression: str, rng: np.random.Generator) -> None:
    ds.LossyImageCompression = "00"
    if compression == "jpeg":
        quality = int(rng.integers(40, 91))
        encoded = [cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, quality])[1].tobytes() for frame in stored]
        ds.PixelData = encapsulate(encoded)
        ds["PixelData"].VR = "OB"
        ds.file_meta.TransferSyntaxUID = JPEGBaseline8Bit
        ds.LossyImageCompression = "01"
        ds.LossyImageCompressionMethod = "ISO_10918_1"
        ds.LossyImageCompressionRatio = f"{stored.nbytes / sum(len(e) for e in encoded):.2f}"
        ds.PhotometricInterpretation = ds.PhotometricInterpretation  # JPEG keeps the grey interpretation
        return
    ds.PixelData = np.ascontiguousarray(stored).tobytes()
    if compression == "rle":
        ds.compress(RLELossless, encoding_plugin="pylibjpeg", generate_instance_uid=False)
    elif compression == "j2k":
        ratio = float(rng.uniform(8, 25))
        ds.compress(JPEG2000, np.ascontiguousarray(stored), j2k_cr=[ratio], generate_instance_uid=False)
        ds.LossyImageCompression = "01"
        ds.LossyImageCompressionMethod = "ISO_15444_1"
        ds.LossyImageCompressionRatio = f"{ratio:.2f}"
