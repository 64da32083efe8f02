"""LabelMe annotation files: reading an annotator's folder into readings, and writing files.

Reading does not go through labelme's ``LabelFile.load``: that loader opens the file named
by ``imagePath`` (or decodes ``imageData``) before we could check where the path points.
Instead the JSON is parsed here with the same validation labelme 6 applies to shapes
(tests/annotations/test_labelme_io.py proves that, for valid files, the labels, shape types,
points and image size agree with ``LabelFile.load``), plus stricter checks of our own:
coordinates must be finite numbers inside ten times the image, and ``imagePath`` must not
leave the annotator folder's parent. The image file itself is never opened or even looked
at; imageHeight/imageWidth come from the JSON, and embedded imageData is only asked for
its header size. Files of the labelme 3 era carry neither (nor ``shape_type``: their
rectangles are four-point polygons); read against a sequence, they take its frame size.

One file is never more than one problem: a number too long or too large for its place, a
name with control characters (shown escaped), anything the file holds that cannot be
read becomes a Problem naming that file, and the folder's other files are read on.

Writing goes through labelme's own ``LabelFile().save`` (into a temporary file, then a
rename), so synthetic annotators and the LabelMe exporter write what LabelMe writes.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import math
import os
import posixpath
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import natsort

from annotations.atomic import atomic_replace
from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.readings import Problem, Reading
from annotations.safe_paths import is_within, read_bytes_within, resolve_within, unsafe_relative_path_reason

MAX_FILE_BYTES = 256 * 1024 * 1024  # a 1024x1024 frame embedded as PNG is a few MiB
HUGE_FACTOR = 10.0  # coordinates beyond ten image sizes are garbage, not a tip
MAX_IMAGE_SIDE = 65535  # DICOM's Rows/Columns cannot say more; a larger size is garbage
MAX_FRAME_DIGITS = 18  # a frame index in a name with more digits is no frame index

FLAG_SEVERAL_TIP_BOXES = "several_tip_boxes"
FLAG_BOX_OUTSIDE_IMAGE = "box_outside_image"
FLAG_IGNORED_TIP_SHAPE = "ignored_tip_shape"  # a tip label drawn as a line, mask, ...

TIP_SHAPE_TYPES = ("rectangle", "point", "circle", "polygon")
# In the Problem of a file drawn on an image of another size; stored problems are matched
# by it (annotations.case_files.problem_frame_flags), so it must not change.
SIZE_MISMATCH = "does not match the sequence"

_INTEGER = re.compile(r"[0-9]+")
_MISSING = object()


# --- records ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Shape:
    """One shape as labelme keeps it (label, type, points and the small extras)."""

    label: str
    shape_type: str
    points: tuple[tuple[float, float], ...]
    group_id: int | None = None
    description: str = ""
    flags: tuple[tuple[str, bool], ...] = ()


@dataclass(frozen=True)
class LabelmeFile:
    """One LabelMe file, validated, with its tip shapes already turned into boxes."""

    path: Path
    image_path: str  # as labelme normalises it: backslashes turned into slashes
    image_height: int
    image_width: int
    has_image_data: bool
    shapes: tuple[Shape, ...]
    checksum: str  # sha256 hex of the file's bytes
    boxes: tuple[Box, ...]  # every tip shape, in file order
    flags: tuple[str, ...]


@dataclass(frozen=True)
class AnnotatorFolder:
    """What one annotator's folder says: one reading per frame, and the files we could not use."""

    folder: Path
    readings: dict[int, Reading] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)
    file_ids: dict[int, tuple[int, int]] = field(default_factory=dict)  # frame -> (device, inode) of its file


# --- reading one file ---------------------------------------------------------------------
def read_labelme_file(
    path: str | os.PathLike,
    *,
    height: int | None = None,
    width: int | None = None,
    labels: Iterable[str] = ("tip",),
    aliases: Iterable[str] | Mapping[str, str] | None = None,
    point_box_size: float = 12.0,
    root: str | os.PathLike | None = None,
) -> LabelmeFile:
    """Read and validate one LabelMe file; raise BadInputError naming the file and the value.

    ``root`` is the folder nothing may leave (default: the parent of the file's folder).
    ``height``/``width``, when given, are the sequence's size the file must declare.
    """
    path = Path(path)
    folder_real = Path(os.path.realpath(os.path.abspath(path.parent)))
    root_real = folder_real.parent if root is None else Path(os.path.realpath(root))
    if not is_within(folder_real, root_real):
        raise BadInputError(f"the file's folder is outside {root_real}", path)
    tip_labels = _tip_label_set(labels, aliases)
    data = read_bytes_within(folder_real / path.name, root_real, path, MAX_FILE_BYTES)
    return _parse(data, path, folder_real, root_real, height, width, tip_labels, point_box_size)


def _parse(
    data: bytes,
    path: Path,
    folder_real: Path,
    root_real: Path,
    height: int | None,
    width: int | None,
    tip_labels: frozenset[str],
    point_box_size: float,
) -> LabelmeFile:
    checksum = hashlib.sha256(data).hexdigest()
    raw = _decode_json(data, path)
    image_path = _checked_image_path(raw, path, folder_real, root_real)
    image_height, image_width, has_image_data = _image_size(raw, path, height, width)
    _check_sequence_size(image_height, image_width, height, width, path)
    shapes_json = raw.get("shapes", _MISSING)
    if shapes_json is _MISSING:
        raise BadInputError("missing key 'shapes'", path)
    if not isinstance(shapes_json, list):
        raise BadInputError(f"'shapes' must be a list, got {_type_name(shapes_json)}", path)
    if raw.get("flags") is not None and not isinstance(raw["flags"], dict):
        raise BadInputError(f"'flags' must be an object, got {_type_name(raw['flags'])}", path)
    shapes = tuple(_parse_shape(s, number, path) for number, s in enumerate(shapes_json, start=1))
    boxes, flags = _tip_boxes(shapes, tip_labels, image_width, image_height, point_box_size, path)
    return LabelmeFile(
        path=path,
        image_path=image_path,
        image_height=image_height,
        image_width=image_width,
        has_image_data=has_image_data,
        shapes=shapes,
        checksum=checksum,
        boxes=boxes,
        flags=flags,
    )


def _decode_json(data: bytes, path: Path) -> dict:
    if not data.strip():
        raise BadInputError("empty file, not a LabelMe JSON file", path)
    try:
        text = data.decode("utf-8-sig")  # tolerate the BOM some Windows editors write
    except UnicodeDecodeError as exc:
        raise BadInputError(f"not UTF-8 text (byte {exc.start}: {data[exc.start:exc.start + 1]!r})", path) from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadInputError(f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", path) from None
    except RecursionError:
        raise BadInputError("not usable JSON: nested too deeply", path) from None
    except ValueError as exc:  # an integer of thousands of digits (Python's int_max_str_digits)
        raise BadInputError(f"not usable JSON: {_one_line(exc)}", path) from None
    if not isinstance(raw, dict):
        raise BadInputError(f"the top level must be a JSON object, got {_type_name(raw)}", path)
    return raw


def _checked_image_path(raw: dict, path: Path, folder_real: Path, root_real: Path) -> str:
    if "imagePath" not in raw:
        raise BadInputError("missing key 'imagePath'", path)
    value = raw["imagePath"]
    if not isinstance(value, str):
        raise BadInputError(f"'imagePath' must be a string, got {_type_name(value)}", path)
    reason = unsafe_relative_path_reason("imagePath", value, folder_real, root_real)
    if reason is not None:
        raise BadInputError(reason, path)
    return value.replace("\\", "/")


def _image_size(raw: dict, path: Path, height: int | None, width: int | None) -> tuple[int, int, bool]:
    image_data = raw.get("imageData")
    if image_data is not None and not isinstance(image_data, str):
        raise BadInputError(f"'imageData' must be base64 text or null, got {_type_name(image_data)}", path)
    declared = {}
    for key in ("imageHeight", "imageWidth"):
        value = raw.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise BadInputError(f"'{key}' must be a positive integer, got {_shown(value)}", path)
        if value > MAX_IMAGE_SIDE:
            raise BadInputError(f"'{key}' {_shown(value)} is not an image size (at most {MAX_IMAGE_SIDE})", path)
        declared[key] = value
    embedded = _embedded_image_size(image_data, path) if image_data else None
    if embedded is not None:
        embedded_width, embedded_height = embedded
        for key, actual in (("imageHeight", embedded_height), ("imageWidth", embedded_width)):
            if key in declared and declared[key] != actual:
                raise BadInputError(f"{key} {declared[key]} does not match the embedded imageData ({actual})", path)
            declared.setdefault(key, actual)
    if not declared and height is not None and width is not None:
        # labelme 3: the size lived in the image file only; the frame it annotates has it.
        declared = {"imageHeight": height, "imageWidth": width}
    for key in ("imageHeight", "imageWidth"):
        if key not in declared:
            raise BadInputError(f"missing key '{key}' (and no imageData to take the size from)", path)
    return declared["imageHeight"], declared["imageWidth"], bool(image_data)


def _embedded_image_size(image_data: str, path: Path) -> tuple[int, int]:
    """(width, height) from the embedded image's header; the pixels are not decoded."""
    import PIL.Image

    try:
        data = base64.b64decode(image_data, validate=False)
        with PIL.Image.open(io.BytesIO(data)) as image:
            return image.size
    except Exception as exc:  # PIL raises many kinds for a broken header; any means "not an image"
        raise BadInputError(f"imageData does not decode as an image ({type(exc).__name__})", path) from None


def _check_sequence_size(image_height: int, image_width: int, height: int | None, width: int | None, path: Path) -> None:
    mismatches = []
    if height is not None and image_height != height:
        mismatches.append(f"imageHeight {image_height} {SIZE_MISMATCH} ({height})")
    if width is not None and image_width != width:
        mismatches.append(f"imageWidth {image_width} {SIZE_MISMATCH} ({width})")
    if mismatches:
        raise BadInputError("; ".join(mismatches), path)


def _parse_shape(shape: Any, number: int, path: Path) -> Shape:
    """Validate one shape as labelme's ``_load_shape_json_obj`` does, and a little more."""
    where = f"shape {number}"
    if not isinstance(shape, dict):
        raise BadInputError(f"{where} must be an object, got {_type_name(shape)}", path)
    label = shape.get("label", _MISSING)
    if label is _MISSING:
        raise BadInputError(f"{where} has no 'label'", path)
    if not isinstance(label, str):
        raise BadInputError(f"{where}: 'label' must be a string, got {_shown(label)}", path)
    where = f"shape {number} ({_shown(label)})"
    points = shape.get("points", _MISSING)
    if points is _MISSING:
        raise BadInputError(f"{where} has no 'points'", path)
    if not isinstance(points, list) or not points:
        raise BadInputError(f"{where}: 'points' must be a non-empty list of [x, y], got {_shown(points)}", path)
    parsed_points = []
    for point in points:
        if not (isinstance(point, list) and len(point) == 2):
            raise BadInputError(f"{where}: a point must be [x, y], got {_shown(point)}", path)
        for value in point:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise BadInputError(f"{where}: coordinate {_shown(value)} is not a number", path)
            if isinstance(value, int) and abs(value) > 2 ** 53:
                raise BadInputError(f"{where}: coordinate {_shown(value)} is too large to be a position", path)
            if not math.isfinite(value):
                raise BadInputError(f"{where}: coordinate {value} is not a finite number", path)
        parsed_points.append((float(point[0]), float(point[1])))
    # labelme 6 requires shape_type; files from labelme 3 and older lack it and meant a polygon.
    shape_type = shape.get("shape_type") or "polygon"
    if not isinstance(shape_type, str):
        raise BadInputError(f"{where}: 'shape_type' must be a string, got {_shown(shape_type)}", path)
    flags = shape.get("flags") or {}
    if not isinstance(flags, dict) or not all(isinstance(k, str) and isinstance(v, bool) for k, v in flags.items()):
        raise BadInputError(f"{where}: 'flags' must map names to true/false, got {_shown(flags)}", path)
    description = shape.get("description")
    if description is not None and not isinstance(description, str):
        raise BadInputError(f"{where}: 'description' must be a string, got {_shown(description)}", path)
    group_id = shape.get("group_id")
    if group_id is not None and (isinstance(group_id, bool) or not isinstance(group_id, int)):
        raise BadInputError(f"{where}: 'group_id' must be an integer, got {_shown(group_id)}", path)
    return Shape(
        label=label,
        shape_type=shape_type,
        points=tuple(parsed_points),
        group_id=group_id,
        description=description or "",
        flags=tuple(flags.items()),
    )


def _tip_boxes(
    shapes: Sequence[Shape],
    tip_labels: frozenset[str],
    image_width: int,
    image_height: int,
    point_box_size: float,
    path: Path,
) -> tuple[tuple[Box, ...], tuple[str, ...]]:
    boxes: list[Box] = []
    ignored_tip_shape = False
    for number, shape in enumerate(shapes, start=1):
        if normalize_label(shape.label) not in tip_labels:
            continue
        where = f"shape {number} ({_shown(shape.label)})"
        if shape.shape_type not in TIP_SHAPE_TYPES:
            ignored_tip_shape = True
            continue
        for x, y in shape.points:
            _check_not_huge(x, y, image_width, image_height, where, path)
        box = shape_to_box(shape, point_box_size, where, path)
        _check_not_huge(box.x1, box.y1, image_width, image_height, where, path)
        _check_not_huge(box.x2, box.y2, image_width, image_height, where, path)
        boxes.append(box)
    flags = []
    if len(boxes) > 1:
        flags.append(FLAG_SEVERAL_TIP_BOXES)
    if any(not box.is_inside(image_width, image_height) for box in boxes):
        flags.append(FLAG_BOX_OUTSIDE_IMAGE)
    if ignored_tip_shape:
        flags.append(FLAG_IGNORED_TIP_SHAPE)
    return tuple(boxes), tuple(flags)


def shape_to_box(shape: Shape, point_box_size: float, where: str, path: Path) -> Box:
    """A tip shape as a box: rectangle corners in any order, a point as a box of the default
    size around it, a circle as its bounding square, a polygon as its bounding box."""
    points = shape.points
    kind = shape.shape_type
    if kind == "point":
        if len(points) != 1:
            raise BadInputError(f"{where}: a point needs 1 point, got {len(points)}", path)
        (x, y), = points
        return Box.from_center(x, y, point_box_size)
    if kind == "circle":
        if len(points) != 2:
            raise BadInputError(f"{where}: a circle needs 2 points (centre, rim), got {len(points)}", path)
        (cx, cy), (rx, ry) = points
        radius = math.hypot(rx - cx, ry - cy)
        if radius == 0:
            raise BadInputError(f"{where}: circle has zero radius", path)
        return Box.from_center(cx, cy, 2 * radius)
    if kind == "rectangle" and len(points) < 2:
        raise BadInputError(f"{where}: a rectangle needs 2 corners, got {len(points)}", path)
    if kind == "polygon" and len(points) < 3:
        raise BadInputError(f"{where}: a polygon needs at least 3 points, got {len(points)}", path)
    # Rectangles have two corners in any order (a few converters write all four).
    xs = [x for x, _ in points]
    ys = [y for _, y in points]
    if min(xs) == max(xs) or min(ys) == max(ys):
        raise BadInputError(f"{where}: {kind} has zero area ({_shown([list(p) for p in points])})", path)
    return Box.from_corners(min(xs), min(ys), max(xs), max(ys))


def _check_not_huge(x: float, y: float, image_width: int, image_height: int, where: str, path: Path) -> None:
    if abs(x) > HUGE_FACTOR * image_width or abs(y) > HUGE_FACTOR * image_height:
        raise BadInputError(
            f"{where}: coordinate ({x:g}, {y:g}) is far outside the {image_width}x{image_height} image", path
        )


# --- labels ---------------------------------------------------------------------------------
def normalize_label(label: str) -> str:
    """Labels compare case-insensitively, without surrounding or repeated whitespace."""
    return " ".join(label.split()).casefold()


def _tip_label_set(labels: Iterable[str], aliases: Iterable[str] | Mapping[str, str] | None) -> frozenset[str]:
    if isinstance(labels, str):
        labels = (labels,)
    names = list(labels) + list(aliases or ())  # a mapping contributes its keys (alias -> label)
    normalized = frozenset(normalize_label(name) for name in names if normalize_label(name))
    if not normalized:
        raise BadInputError("no tip label names given", ", ".join(map(repr, names)) or "labels")
    return normalized


# --- reading a folder -----------------------------------------------------------------------
def read_annotator_folder(
    folder: str | os.PathLike,
    *,
    frames: int,
    height: int,
    width: int,
    labels: Iterable[str] = ("tip",),
    aliases: Iterable[str] | Mapping[str, str] | None = None,
    point_box_size: float = 12.0,
    frame_names: Sequence[str] | None = None,
) -> AnnotatorFolder:
    """Every ``*.json`` file of ``folder`` (not recursive, natural order) as one reading per frame.

    A file that cannot be used becomes a Problem and the job goes on; only a missing or
    unreadable folder raises BadInputError. Problem and Reading name files relative to the
    folder's parent (``annotator_b/frame_0031.json``).
    """
    given = Path(os.path.abspath(folder))
    if not given.exists():
        raise BadInputError("annotator folder does not exist", folder)
    if not given.is_dir():
        raise BadInputError("annotator folder is not a folder", folder)
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
        raise BadInputError(f"frames must be a non-negative integer, got {frames!r}", folder)
    folder_real = Path(os.path.realpath(given))
    root_real = folder_real.parent
    tip_labels = _tip_label_set(labels, aliases)
    try:
        names = [entry.name for entry in os.scandir(folder_real) if _is_label_file_name(entry.name)]
    except OSError as exc:
        raise BadInputError(f"cannot list the annotator folder ({exc.strerror or exc})", folder) from None
    frame_lookup = _FrameLookup(frame_names)

    result = AnnotatorFolder(folder=given)
    if not names:  # a wrong path more often than a reader who marked nothing: say so
        result.problems.append(Problem(f"{given.name}/", "the annotator folder holds no LabelMe (.json) file"))
    first_file_of_frame: dict[int, str] = {}
    for name in natsort.natsorted(names):
        relative = f"{given.name}/{name}"
        display_path = given / name
        try:
            data = read_bytes_within(folder_real / name, root_real, display_path, MAX_FILE_BYTES)
            record = _parse(data, display_path, folder_real, root_real, height, width, tip_labels, point_box_size)
            frame = frame_lookup.frame_of(record.image_path, name)
        except BadInputError as exc:
            result.problems.append(Problem(relative, exc.reason))
            continue
        except (ValueError, TypeError, OverflowError, RecursionError, UnicodeError) as exc:
            # Whatever else one file holds that cannot be read, it is that file's problem.
            result.problems.append(Problem(relative, f"cannot be read: {type(exc).__name__}: {_one_line(exc)[:200]}"))
            continue
        if frame is None:
            result.problems.append(Problem(relative, f"no frame index in imagePath {_shown(record.image_path)} or the file name"))
            continue
        if not 0 <= frame < frames:
            result.problems.append(Problem(relative, f"frame {frame} is outside the sequence (frames 0..{frames - 1})"))
            continue
        if frame in first_file_of_frame:
            result.problems.append(
                Problem(relative, f"frame {frame} is already read from {first_file_of_frame[frame]}; this file is not used")
            )
            continue
        first_file_of_frame[frame] = relative
        result.readings[frame] = Reading(
            frame=frame, file=relative, checksum=record.checksum, boxes=record.boxes, flags=record.flags
        )
        identity = _file_identity(folder_real / name, root_real)
        if identity is not None:
            result.file_ids[frame] = identity
    return result


def _file_identity(path: Path, root: Path) -> tuple[int, int] | None:
    """(device, inode) of the file a name leads to (through links inside ``root``), or None."""
    try:
        info = os.stat(resolve_within(path, root))
    except (BadInputError, OSError):
        return None
    return info.st_dev, info.st_ino


def _is_label_file_name(name: str) -> bool:
    # Hidden files are skipped: "._frame_0001.json" is macOS metadata, ".x.json.tmp" a write in progress.
    return name.lower().endswith(".json") and not name.startswith(".")


class _FrameLookup:
    """imagePath or file name -> 0-based frame index."""

    def __init__(self, frame_names: Sequence[str] | None):
        self.by_name: dict[str, int] = {}
        self.by_stem: dict[str, int] = {}
        for index, name in enumerate(frame_names or ()):
            base = posixpath.basename(str(name).replace("\\", "/"))
            self.by_name.setdefault(base, index)
            self.by_stem.setdefault(posixpath.splitext(base)[0], index)

    def frame_of(self, image_path: str, json_name: str) -> int | None:
        image_base = posixpath.basename(image_path)
        image_stem = posixpath.splitext(image_base)[0]
        json_stem = posixpath.splitext(json_name)[0]
        if image_base in self.by_name:
            return self.by_name[image_base]
        for stem in (image_stem, json_stem):
            if stem and stem in self.by_stem:  # frame_0003.jpg annotated, frame_0003.png on disk
                return self.by_stem[stem]
        for stem in (image_stem, json_stem):
            numbers = _INTEGER.findall(stem)
            if numbers and len(numbers[-1].lstrip("0")) <= MAX_FRAME_DIGITS:
                return int(numbers[-1])
        return None


# --- writing --------------------------------------------------------------------------------
def rectangle_shape(box: Box, label: str = "tip") -> dict:
    """A LabelMe rectangle shape (two corners, top-left first) for ``write_labelme_file``."""
    return _shape_dict(label, "rectangle", [[box.x1, box.y1], [box.x2, box.y2]])


def point_shape(x: float, y: float, label: str = "tip") -> dict:
    return _shape_dict(label, "point", [[float(x), float(y)]])


def circle_shape(cx: float, cy: float, radius: float, label: str = "tip") -> dict:
    return _shape_dict(label, "circle", [[float(cx), float(cy)], [float(cx) + float(radius), float(cy)]])


def polygon_shape(points: Sequence[Sequence[float]], label: str = "tip") -> dict:
    return _shape_dict(label, "polygon", [[float(x), float(y)] for x, y in points])


def _shape_dict(label: str, shape_type: str, points: list[list[float]]) -> dict:
    # The keys LabelMe itself saves for a shape.
    return {
        "label": label,
        "points": points,
        "group_id": None,
        "description": "",
        "shape_type": shape_type,
        "flags": {},
        "mask": None,
    }


def label_file_class():
    """labelme's own ``LabelFile``, imported on first use (labelme pulls in Qt).

    Importing it sets ``PIL.Image.MAX_IMAGE_PIXELS`` to None for the whole process; the
    limit is put back, so that image frames tiptrack opens afterwards (a review server that
    exported LabelMe once) are still refused when a header claims an enormous size.
    """
    import PIL.Image

    limit = PIL.Image.MAX_IMAGE_PIXELS
    from labelme._label_file import LabelFile

    PIL.Image.MAX_IMAGE_PIXELS = limit
    return LabelFile


def write_labelme_file(
    path: str | os.PathLike,
    *,
    image_path: str,
    height: int,
    width: int,
    shapes: Sequence[dict],
    image_data: bytes | None = None,
) -> Path:
    """Write a LabelMe file with labelme's own writer; it appears whole or not at all.

    ``image_data`` is the image file's bytes (PNG/JPEG) to embed, or None for a file that
    refers to ``image_path`` only (what LabelMe saves with "Save image data" off).
    """
    path = Path(path)
    try:
        with atomic_replace(path) as temporary:
            label_file_class()().save(str(temporary), list(shapes), image_path, int(height), int(width), image_data)
    except Exception as exc:
        if isinstance(exc, (OSError, ValueError, TypeError)) or type(exc).__name__.startswith("LabelFile"):
            raise BadInputError(f"cannot write the LabelMe file: {exc}", path) from None
        raise
    return path


write_labelme = write_labelme_file  # the name the helper brief planned


# --- small helpers ---------------------------------------------------------------------------
def _type_name(value: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "true/false", type(None): "null"}.get(
        type(value), "a number" if isinstance(value, (int, float)) else type(value).__name__
    )


def _shown(value: Any, limit: int = 80) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10 ** 60:
        return f"a number of {len(str(abs(value)))} digits"
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__

