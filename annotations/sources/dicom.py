"""DICOM sources: one single- or multi-frame file, or a folder of single-frame files.

Frames are decoded one at a time with ``pydicom.pixels.pixel_array(file, index=i)``,
which reads only that frame's bytes (or fragments) from disk; the whole pixel data of
a long run is never loaded.

Before any frame is decoded, the header's claims are checked against the pixel data
element (its length, or its fragments when encapsulated): a file whose NumberOfFrames
or size disagrees with its data is refused, rather than read as fewer frames than it
holds, and one frame's declared size must fit ``MAX_FRAME_BYTES`` (a header of a few
bytes can claim 40000 x 40000 pixels).
"""

from __future__ import annotations

import os
import struct
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pydicom
from pydicom.dataset import Dataset
from pydicom.errors import InvalidDicomError
from pydicom.pixels import apply_color_lut, get_decoder, pixel_array

from annotations.errors import BadInputError, UnsupportedEncodingError
from annotations.sources import dicom_tags
from annotations.sources.base import Sequence, sample_indices
from annotations.sources.display import DisplayMapping, percentile_window

# (7FE0,0010) Pixel Data, (7FE0,0008) Float Pixel Data, (7FE0,0009) Double Float Pixel Data,
# in little- and big-endian byte order.
_PIXEL_TAGS = {bytes.fromhex(tag) for tag in ("e07f1000", "e07f0800", "e07f0900", "7fe00010", "7fe00008", "7fe00009")}
_LUMA = np.array([0.299, 0.587, 0.114])
# The largest frame decoded: 16384 x 16384 at 8 bits, 8192 x 8192 at 16 bits x 2 (RGB at 8 bits: 9459 x 9459).
MAX_FRAME_BYTES = 256 * 1024 * 1024
_UNDEFINED_LENGTH = 0xFFFFFFFF
_ITEM, _SEQUENCE_END = (0xFFFE, 0xE000), (0xFFFE, 0xE0DD)
_RLE = "1.2.840.10008.1.2.5"


@contextmanager
def _quiet():
    """pydicom warns about every slightly odd value; the user cannot act on those."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


class DicomHeader:
    """The header of one DICOM image file, checked to be decodable."""

    def __init__(self, path: Path):
        self.path = path
        self.dataset, extent = _read_header(path)
        with _quiet():
            try:
                self._describe(self.dataset, extent)
            except (TypeError, ValueError, AttributeError, OverflowError) as exc:
                raise BadInputError(f"malformed DICOM image header: {_one_line(exc)}", path) from None

    def _describe(self, ds: Dataset, extent: "_PixelExtent | None") -> None:
        path = self.path
        if extent is None:
            raise BadInputError("DICOM file has no pixel data (or its header is truncated)", path)
        if "Rows" not in ds or "Columns" not in ds:
            raise BadInputError("DICOM image has no Rows/Columns", path)
        _check_decoder(ds, path)
        self.rows = int(ds.Rows)
        self.columns = int(ds.Columns)
        declared = ds.get("NumberOfFrames")
        self.frames = 1 if declared is None or str(declared).strip() == "" else int(declared)
        if self.rows <= 0 or self.columns <= 0 or self.frames <= 0:
            raise BadInputError(f"DICOM image has {self.frames} frames of {self.rows}x{self.columns}", path)
        _check_extent(ds, extent, self.frames, self.rows, self.columns, path)
        self.bits_stored = int(ds.get("BitsStored") or ds.get("BitsAllocated") or 8)
        self.signed = int(ds.get("PixelRepresentation") or 0) == 1
        self.photometric = str(ds.get("PhotometricInterpretation", "MONOCHROME2")).strip().upper()
        self.modality = str(ds.Modality) if ds.get("Modality") else None
        self.instance_uid = str(ds.SOPInstanceUID) if ds.get("SOPInstanceUID") else None
        self.instance_number = _integer(ds.get("InstanceNumber"))

    def decode(self, source, index: int) -> np.ndarray:
        """Frame ``index`` from ``source`` (an open file or a path) as a 2-D grey array."""
        try:
            with _quiet():
                array = pixel_array(source, index=index)
        except Exception as exc:  # decoders raise anything from ValueError to RuntimeError
            raise BadInputError(
                f"cannot decode frame {index}, pixel data truncated or corrupt: {_one_line(exc)}", self.path
            ) from exc
        if self.photometric == "PALETTE COLOR":
            array = apply_color_lut(array, self.dataset)
        if array.ndim == 3:
            array = _to_grey(array)
        if array.shape != (self.rows, self.columns):
            raise BadInputError(f"frame {index} decoded to shape {array.shape}, expected {self.rows}x{self.columns}", self.path)
        return array

    def display_mapping(self, samples) -> DisplayMapping:
        invert = self.photometric == "MONOCHROME1"
        if self.bits_stored <= 8 and not self.signed:
            return DisplayMapping(invert=invert)
        slope, intercept = dicom_tags.rescale(self.dataset)
        window = dicom_tags.window(self.dataset)
        if window is None:
            window = percentile_window(sample * slope + intercept for sample in samples())
        return DisplayMapping(window=window, slope=slope, intercept=intercept, invert=invert)


class _PixelExtent:
    """What the pixel data element holds, read from its element and item headers only."""

    def __init__(self, length: int | None, fragment_starts: list[bytes] | None, offset_table_frames: int | None):
        self.length = length  # bytes of native pixel data; None when encapsulated
        self.fragment_starts = fragment_starts  # the first bytes of each fragment (encapsulated)
        self.offset_table_frames = offset_table_frames  # frames in a non-empty Basic Offset Table


def _read_header(path: Path) -> tuple[Dataset, "_PixelExtent | None"]:
    try:
        with _quiet(), open(path, "rb") as handle:
            ds = pydicom.dcmread(handle, stop_before_pixels=True)
            # dcmread stops at the pixel data element's tag, if there is one.
            tag = handle.read(4)
            extent = _read_extent(handle, ds) if tag in _PIXEL_TAGS else None
    except InvalidDicomError:
        raise BadInputError("not a DICOM file (no DICM marker)", path) from None
    except OSError as exc:
        raise BadInputError(f"cannot read file: {exc.strerror or exc}", path) from None
    except Exception as exc:
        raise BadInputError(f"malformed or truncated DICOM header: {_one_line(exc)}", path) from None
    if "TransferSyntaxUID" not in getattr(ds, "file_meta", {}):
        raise BadInputError("DICOM file meta has no TransferSyntaxUID", path)
    return ds, extent


def _read_extent(handle, ds: Dataset) -> "_PixelExtent | None":
    """The pixel data element's length, or its fragments' first bytes, from ``handle`` (just past
    the element's tag). None when the element is cut off (a truncated file)."""
    syntax = ds.file_meta.get("TransferSyntaxUID") if hasattr(ds, "file_meta") else None
    if syntax is None:
        return None
    endian = "<" if syntax.is_little_endian else ">"
    if syntax.is_implicit_VR:
        header = handle.read(4)
        if len(header) < 4:
            return None
        (length,) = struct.unpack(f"{endian}L", header)
    else:
        header = handle.read(8)  # VR, two reserved bytes, 32-bit length (OB, OW, OF, OD)
        if len(header) < 8:
            return None
        (length,) = struct.unpack(f"{endian}L", header[4:])
    if length != _UNDEFINED_LENGTH:
        return _PixelExtent(length, None, None)
    starts: list[bytes] = []
    offset_table = None
    first = True
    while True:
        item = handle.read(8)
        if len(item) < 8:
            break  # cut off: the decoder says which frame is missing
        group, element, item_length = struct.unpack(f"{endian}HHL", item)
        if (group, element) == _SEQUENCE_END or (group, element) != _ITEM or item_length == _UNDEFINED_LENGTH:
            break
        if first:  # the Basic Offset Table: one 32-bit offset per frame, or empty
            offset_table = item_length // 4 if item_length else None
            handle.seek(item_length, os.SEEK_CUR)
            first = False
            continue
        head = handle.read(min(item_length, 12))
        starts.append(head)
        handle.seek(item_length - len(head), os.SEEK_CUR)
    return _PixelExtent(None, starts, offset_table)


def _check_extent(ds: Dataset, extent: _PixelExtent, frames: int, rows: int, columns: int, path: Path) -> None:
    """Refuse a header that claims more or fewer frames, or another size, than the pixel data holds."""
    samples = int(ds.get("SamplesPerPixel") or 1)
    bits_allocated = int(ds.get("BitsAllocated") or 8)
    decoded_bytes = rows * columns * samples * max(8, bits_allocated) // 8
    if decoded_bytes > MAX_FRAME_BYTES:
        raise BadInputError(
            f"declares frames of {columns}x{rows} pixels x {samples} sample(s) at {bits_allocated} bits "
            f"({decoded_bytes / 2**20:.0f} MiB a frame), more than the {MAX_FRAME_BYTES // 2**20} MiB a frame may take",
            path,
        )
    if extent.length is not None:
        frame_bits = rows * columns * samples * bits_allocated
        expected = (frame_bits * frames + 7) // 8
        held = extent.length * 8 // frame_bits
        if extent.length < expected or held > frames:
            raise BadInputError(
                f"declares {frames} frame(s) of {columns}x{rows}, {expected} bytes of pixel data; the data has "
                f"{extent.length} bytes ({held} frame(s) of that size)",
                path,
            )
        return
    found = _encapsulated_frames(ds, extent)
    if found is not None and found != frames:
        raise BadInputError(f"declares {frames} frame(s); its compressed pixel data holds {found}", path)


def _encapsulated_frames(ds: Dataset, extent: _PixelExtent) -> int | None:
    """Frames in encapsulated pixel data: the offset table's entries, else the fragments that
    start a frame (an image's first marker; every RLE fragment is one frame)."""
    if extent.offset_table_frames:
        return extent.offset_table_frames
    if "ExtendedOffsetTable" in ds:
        return len(ds.ExtendedOffsetTable) // 8
    starts = extent.fragment_starts or []
    if str(ds.file_meta.TransferSyntaxUID) == _RLE:
        return len(starts)
    markers = (b"\xff\xd8", b"\xff\x4f\xff\x51", b"\x00\x00\x00\x0cjP  ")  # JPEG SOI, JPEG 2000 codestream, JP2
    counted = sum(1 for head in starts if head.startswith(markers))
    return counted or None


def _check_decoder(ds: Dataset, path: Path) -> None:
    uid = ds.file_meta.TransferSyntaxUID
    name = f"{uid.name} [{uid}]" if uid.name != str(uid) else str(uid)
    try:
        decoder = get_decoder(uid)
    except NotImplementedError:
        raise UnsupportedEncodingError(f"unsupported transfer syntax {name}: pydicom has no decoder for it", path) from None
    if not decoder.is_available:
        raise UnsupportedEncodingError(
            f"unsupported transfer syntax {name}: no decoding plugin installed "
            "(pylibjpeg-libjpeg, pylibjpeg-openjpeg, pylibjpeg-rle or python-gdcm)",
            path,
        )


def _to_grey(array: np.ndarray) -> np.ndarray:
    grey = array[..., :3].astype(np.float64) @ _LUMA
    return np.rint(grey).astype(array.dtype)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def _integer(value) -> int | None:
    try:
        return int(value)
    except (TypeError, ValueError):
        return None


def read_header_without_pixels(path: Path) -> Dataset:
    try:
        with _quiet():
            return pydicom.dcmread(path, stop_before_pixels=True)
    except Exception as exc:  # the file changed or vanished since it was opened
        raise BadInputError(f"cannot read DICOM header: {_one_line(exc)}", path) from None


class DicomFileSequence(Sequence):
    """One DICOM file, single- or multi-frame (XA, RF, Secondary Capture, ...)."""

    kind = "dicom"

    def __init__(self, path: str | os.PathLike, cache_frames: int = 64):
        path = Path(path)
        self._header = DicomHeader(path)
        spacing, source = dicom_tags.pixel_spacing(self._header.dataset)
        super().__init__(
            path,
            frames=self._header.frames,
            height=self._header.rows,
            width=self._header.columns,
            bits_stored=self._header.bits_stored,
            modality=self._header.modality,
            pixel_spacing_mm=spacing,
            spacing_source=source,
            frame_time_ms=dicom_tags.frame_time_ms(self._header.dataset),
            cache_frames=cache_frames,
        )
        self._handle = open(path, "rb")
        try:
            # A truncated file fails here, on open, rather than in the middle of a review.
            for index in {0, len(self) - 1}:
                self._stored(index)
        except BaseException:
            self.close()
            raise

    def _decode(self, index: int) -> np.ndarray:
        return self._header.decode(self._handle, index)

    def _display_mapping(self) -> DisplayMapping:
        return self._header.display_mapping(lambda: [self._stored(i) for i in sample_indices(len(self))])

    def frame_key(self, index: int) -> str:
        index = self.check_index(index)
        return f"{self._header.instance_uid or self.path.name}:{index}"

    def header(self) -> Dataset:
        return read_header_without_pixels(self.path)

    def _release(self) -> None:
        handle = getattr(self, "_handle", None)
        if handle is not None:
            handle.close()


class DicomFolderSequence(Sequence):
    """A folder of single-frame DICOM files, in InstanceNumber order."""

    kind = "dicom_folder"

    def __init__(self, folder: str | os.PathLike, files: list[Path], cache_frames: int = 64):
        folder = Path(folder)
        headers = [DicomHeader(path) for path in files]
        headers.sort(key=lambda h: (h.instance_number is None, h.instance_number or 0))
        for before, header in zip(headers, headers[1:]):
            if header.instance_number is not None and header.instance_number == before.instance_number:
                raise BadInputError(
                    f"InstanceNumber {header.instance_number} is also that of {before.path.name}: two files claim "
                    "one frame (two series in one folder, or a copied file?)",
                    header.path,
                )
        first = headers[0]
        for header in headers:
            if header.frames != 1:
                raise BadInputError(
                    f"multi-frame file ({header.frames} frames) in a folder of single frames; open the file itself",
                    header.path,
                )
            if (header.rows, header.columns) != (first.rows, first.columns):
                raise BadInputError(
                    f"frame size {header.rows}x{header.columns} differs from {first.rows}x{first.columns} "
                    f"of {first.path.name}",
                    header.path,
                )
            if header.bits_stored != first.bits_stored or header.photometric != first.photometric:
                raise BadInputError(f"pixel format differs from {first.path.name}", header.path)
        self._headers = headers
        spacing, source = dicom_tags.pixel_spacing(first.dataset)
        super().__init__(
            folder,
            frames=len(headers),
            height=first.rows,
            width=first.columns,
            bits_stored=first.bits_stored,
            modality=first.modality,
            pixel_spacing_mm=spacing,
            spacing_source=source,
            frame_time_ms=dicom_tags.frame_time_ms(first.dataset),
            cache_frames=cache_frames,
        )
        self._stored(0)

    @property
    def files(self) -> list[Path]:
        return [header.path for header in self._headers]

    def _decode(self, index: int) -> np.ndarray:
        header = self._headers[index]
        return header.decode(header.path, 0)

    def _display_mapping(self) -> DisplayMapping:
        return self._headers[0].display_mapping(lambda: [self._stored(i) for i in sample_indices(len(self))])

    def frame_key(self, index: int) -> str:
        header = self._headers[self.check_index(index)]
        return f"{header.instance_uid or header.path.name}:0"

    def header(self) -> Dataset:
        return read_header_without_pixels(self._headers[0].path)
