"""LabelMe reading and writing, on real files: written by labelme's own LabelFile.save or by
hand, and checked against labelme's own LabelFile.load where labelme can read them."""

from __future__ import annotations

import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import PIL.Image
import pytest
from labelme._label_file import LabelFile, LabelFileReadError

from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.labelme_io import (
    AnnotatorFolder,
    circle_shape,
    point_shape,
    polygon_shape,
    read_annotator_folder,
    read_labelme_file,
    rectangle_shape,
    write_labelme_file,
)

HEIGHT, WIDTH, FRAMES = 48, 64, 6

# Every file the process opens while `_OPENED` is being recorded (os.open and open() both
# raise the "open" audit event). Audit hooks cannot be removed, so this one only records
# while a test asks it to.
_OPENED: list[str] | None = None


def _audit(event: str, args: tuple) -> None:
    if _OPENED is not None and event == "open" and args and isinstance(args[0], (str, bytes, os.PathLike)):
        _OPENED.append(os.fsdecode(args[0]))


sys.addaudithook(_audit)


_CODE_FOLDERS = {Path(sys.prefix).resolve(), Path(sys.base_prefix).resolve(), Path(__file__).resolve().parents[2]}


def recording_opens(function, *args, **kwargs):
    """Call function; also return every file it opened, except Python code an import may load."""
    global _OPENED
    _OPENED = []
    try:
        result = function(*args, **kwargs)
        return result, [name for name in _OPENED if not any(Path(name).resolve().is_relative_to(code) for code in _CODE_FOLDERS)]
    finally:
        _OPENED = None


def png_bytes(height: int = HEIGHT, width: int = WIDTH, value: int = 90) -> bytes:
    buffer = io.BytesIO()
    PIL.Image.fromarray(np.full((height, width), value, np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


@pytest.fixture
def case(tmp_path: Path) -> Path:
    """case/frames/frame_000N.png, case/annotator_a/ (empty): the synthetic layout."""
    case = tmp_path / "case"
    (case / "frames").mkdir(parents=True)
    (case / "annotator_a").mkdir()
    for index in range(FRAMES):
        (case / "frames" / f"frame_{index:04d}.png").write_bytes(png_bytes(value=10 * index))
    return case


def write(case: Path, name: str, shapes: list[dict], image_path: str | None = None, **kwargs) -> Path:
    frame = name.split(".")[0]
    return write_labelme_file(
        case / "annotator_a" / name,
        image_path=image_path if image_path is not None else f"../frames/{frame}.png",
        height=kwargs.pop("height", HEIGHT),
        width=kwargs.pop("width", WIDTH),
        shapes=shapes,
        **kwargs,
    )


def write_raw(case: Path, name: str, content: str | bytes) -> Path:
    path = case / "annotator_a" / name
    path.write_bytes(content.encode("utf-8") if isinstance(content, str) else content)
    return path


def labelme_json(shapes: list, image_path: str = "../frames/frame_0001.png", **top) -> str:
    document = {"version": "5.5.0", "flags": {}, "shapes": shapes, "imagePath": image_path,
                "imageData": None, "imageHeight": HEIGHT, "imageWidth": WIDTH}
    document.update(top)
    return json.dumps(document)


def tip_rectangle(points) -> dict:
    return {"label": "tip", "points": points, "group_id": None, "description": "",
            "shape_type": "rectangle", "flags": {}}


def read(case: Path, **kwargs) -> AnnotatorFolder:
    kwargs.setdefault("frames", FRAMES)
    kwargs.setdefault("height", HEIGHT)
    kwargs.setdefault("width", WIDTH)
    return read_annotator_folder(case / "annotator_a", **kwargs)


def only_problem(result: AnnotatorFolder, file: str) -> str:
    assert [p.file for p in result.problems] == [file], result.problems
    return result.problems[0].message


# --- shapes --------------------------------------------------------------------------------
def test_rectangle_written_by_labelme_reads_back_with_corners_in_any_order(case):
    write(case, "frame_0001.json", [rectangle_shape(Box(10, 12, 22, 24))])
    reversed_corners = tip_rectangle([[40.0, 30.5], [28.0, 18.5]])
    write(case, "frame_0002.json", [reversed_corners])
    result = read(case)
    assert result.problems == []
    assert result.readings[1].box == Box(10, 12, 22, 24)
    assert result.readings[2].box == Box(28, 18.5, 40, 30.5)
    assert result.readings[2].flags == ()
    assert result.readings[1].file == "annotator_a/frame_0001.json"


def test_point_becomes_a_box_of_the_configured_size(case):
    write(case, "frame_0001.json", [point_shape(30, 20)])
    assert read(case).readings[1].box == Box(24, 14, 36, 26)
    assert read(case, point_box_size=8).readings[1].box == Box(26, 16, 34, 24)


def test_circle_becomes_its_bounding_square_and_polygon_its_bounding_box(case):
    write(case, "frame_0001.json", [circle_shape(30, 20, 5)])
    rim_not_on_axis = circle_shape(30, 20, 1)
    rim_not_on_axis["points"][1] = [33.0, 24.0]  # radius 5
    write(case, "frame_0002.json", [rim_not_on_axis])
    write(case, "frame_0003.json", [polygon_shape([(10, 10), (20, 12), (14, 25)])])
    result = read(case)
    assert result.problems == []
    assert result.readings[1].box == Box(25, 15, 35, 25)
    assert result.readings[2].box == Box(25, 15, 35, 25)
    assert result.readings[3].box == Box(10, 10, 20, 25)


def test_other_labels_are_ignored_and_other_tip_shape_types_are_flagged(case):
    catheter = polygon_shape([(1, 1), (5, 1), (5, 5)], label="catheter")
    write(case, "frame_0001.json", [catheter])
    line = rectangle_shape(Box(1, 1, 9, 9))
    line["shape_type"] = "line"
    write(case, "frame_0002.json", [line, rectangle_shape(Box(5, 5, 15, 15))])
    result = read(case)
    assert result.problems == []
    assert result.readings[1].boxes == () and result.readings[1].box is None
    assert result.readings[1].flags == ()
    assert result.readings[2].boxes == (Box(5, 5, 15, 15),)
    assert result.readings[2].flags == ("ignored_tip_shape",)


def test_labels_and_aliases_are_case_insensitive_and_stripped(case):
    write(case, "frame_0001.json", [rectangle_shape(Box(1, 1, 9, 9), label="  TIP ")])
    write(case, "frame_0002.json", [rectangle_shape(Box(2, 2, 9, 9), label="Guidewire  Tip")])
    write(case, "frame_0003.json", [rectangle_shape(Box(3, 3, 9, 9), label="tip_a")])
    default = read(case)
    assert default.readings[1].box == Box(1, 1, 9, 9)
    assert default.readings[2].box is None and default.readings[3].box is None
    configured = read(case, labels=("tip_a",), aliases=("guidewire tip",))
    assert configured.readings[1].box is None
    assert configured.readings[2].box == Box(2, 2, 9, 9)
    assert configured.readings[3].box == Box(3, 3, 9, 9)
    as_mapping = read(case, labels=("tip",), aliases={"GUIDEWIRE TIP": "tip"})
    assert as_mapping.readings[2].box == Box(2, 2, 9, 9)


def test_several_tip_boxes_keep_all_and_the_first_is_the_box(case):
    write(case, "frame_0001.json", [rectangle_shape(Box(1, 1, 9, 9)), point_shape(30, 30)])
    reading = read(case).readings[1]
    assert reading.boxes == (Box(1, 1, 9, 9), Box(24, 24, 36, 36))
    assert reading.box == Box(1, 1, 9, 9)
    assert reading.flags == ("several_tip_boxes",)


def test_box_outside_the_image_is_kept_and_flagged(case):
    write(case, "frame_0001.json", [rectangle_shape(Box(58, 40, 70, 52))])
    write(case, "frame_0002.json", [rectangle_shape(Box(52, 36, 64, 48))])  # touching the edge is inside
    result = read(case)
    assert result.readings[1].box == Box(58, 40, 70, 52)
    assert result.readings[1].flags == ("box_outside_image",)
    assert result.readings[2].flags == ()


def test_checksum_is_the_sha256_of_the_file(case):
    import hashlib

    path = write(case, "frame_0001.json", [point_shape(30, 20)])
    assert read(case).readings[1].checksum == hashlib.sha256(path.read_bytes()).hexdigest()


# --- layouts and agreement with labelme ------------------------------------------------------
def test_both_layouts_with_and_without_embedded_image_data(case):
    (case / "annotator_a" / "frame_0002.png").write_bytes(png_bytes())
    write(case, "frame_0001.json", [rectangle_shape(Box(1, 2, 11, 12))])  # ../frames/frame_0001.png
    write(case, "frame_0002.json", [rectangle_shape(Box(2, 2, 12, 12))], image_path="frame_0002.png")
    write(case, "frame_0003.json", [rectangle_shape(Box(3, 2, 13, 12))], image_data=png_bytes())
    result = read(case)
    assert result.problems == []
    assert {frame: r.box.x1 for frame, r in result.readings.items()} == {1: 1, 2: 2, 3: 3}
    assert json.loads((case / "annotator_a" / "frame_0003.json").read_text())["imageData"]


VALID_SHAPE_SETS = [
    [rectangle_shape(Box(10, 12, 22, 24))],
    [tip_rectangle([[40.0, 30.5], [28.0, 18.5]]), polygon_shape([(1, 1), (5, 1), (5, 5)], label="catheter")],
    [point_shape(30, 20, label="Tip"), circle_shape(10, 10, 4, label="tip")],
    [{**polygon_shape([(10, 10), (20, 12), (14, 25)]), "group_id": 3, "description": "bent", "flags": {"hard": True}}],
    [],
]


@pytest.mark.parametrize("layout", ["beside", "frames", "embedded"])
@pytest.mark.parametrize("shape_set", range(len(VALID_SHAPE_SETS)))
def test_agrees_with_labelme_load_on_valid_files(case, layout, shape_set):
    shapes = VALID_SHAPE_SETS[shape_set]
    if layout == "beside":
        (case / "annotator_a" / "frame_0001.png").write_bytes(png_bytes())
        path = write(case, "frame_0001.json", shapes, image_path="frame_0001.png")
    elif layout == "frames":
        path = write(case, "frame_0001.json", shapes)
    else:
        path = write(case, "frame_0001.json", shapes, image_path="missing.png", image_data=png_bytes())
    ours = read_labelme_file(path, height=HEIGHT, width=WIDTH)
    theirs = LabelFile(str(path))
    assert ours.image_path == theirs.image_path
    with PIL.Image.open(io.BytesIO(theirs.image_data)) as image:
        assert (ours.image_width, ours.image_height) == image.size
    assert len(ours.shapes) == len(theirs.shapes)
    for mine, labelme_shape in zip(ours.shapes, theirs.shapes):
        assert mine.label == labelme_shape["label"]
        assert mine.shape_type == labelme_shape["shape_type"]
        assert [list(p) for p in mine.points] == labelme_shape["points"]
        assert mine.group_id == labelme_shape["group_id"]
        assert mine.description == labelme_shape["description"]
        assert dict(mine.flags) == labelme_shape["flags"]


@pytest.mark.parametrize(
    "shape",
    [
        {"points": [[1, 2]], "shape_type": "point"},  # no label
        {"label": 7, "points": [[1, 2]], "shape_type": "point"},
        {"label": "tip", "points": [], "shape_type": "point"},
        {"label": "tip", "points": [[1, 2, 3]], "shape_type": "point"},
        {"label": "tip", "points": [["1", 2]], "shape_type": "point"},
        {"label": "tip", "points": [[1, 2]], "shape_type": "point", "group_id": "a"},
        {"label": "tip", "points": [[1, 2]], "shape_type": "point", "flags": {"x": 1}},
    ],
)
def test_rejects_the_shapes_labelme_rejects(case, shape):
    path = write_raw(case, "frame_0001.json", labelme_json([shape]))
    with pytest.raises(LabelFileReadError):
        LabelFile(str(path))
    with pytest.raises(BadInputError) as error:
        read_labelme_file(path, height=HEIGHT, width=WIDTH)
    assert error.value.where == str(path)
    assert "shape 1" in error.value.reason


def test_writer_is_atomic_and_leaves_no_temporary_file(case):
    write(case, "frame_0001.json", [point_shape(3, 4)])
    assert sorted(p.name for p in (case / "annotator_a").iterdir()) == ["frame_0001.json"]
    with pytest.raises(BadInputError):  # labelme's writer checks embedded data against the size
        write(case, "frame_0002.json", [], image_data=png_bytes(height=10, width=10))
    assert sorted(p.name for p in (case / "annotator_a").iterdir()) == ["frame_0001.json"]


def test_writing_keeps_pils_image_size_limit(tmp_path):
    # A fresh process: importing labelme's LabelFile sets PIL.Image.MAX_IMAGE_PIXELS to None.
    import subprocess

    code = (
        "import PIL.Image\n"
        "before = PIL.Image.MAX_IMAGE_PIXELS\n"
        "from annotations.labelme_io import write_labelme_file\n"
        f"write_labelme_file({str(tmp_path / 'frame_0000.json')!r}, image_path='frame_0000.png', height=4, width=4, shapes=[])\n"
        "assert before and PIL.Image.MAX_IMAGE_PIXELS == before, PIL.Image.MAX_IMAGE_PIXELS\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[2], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr


# --- frame matching -----------------------------------------------------------------------------
def test_frame_from_image_path_then_from_the_file_name(case):
    write(case, "annotation.json", [point_shape(5, 5)], image_path="../frames/run3_frame_0004.png")
    write(case, "run7_frame_0002.json", [point_shape(6, 6)], image_path="../frames/image.png")
    write(case, "frame_0003.json", [point_shape(7, 7)], image_path="..\\frames\\frame_0005.png")  # Windows-made
    result = read(case)
    assert result.problems == []
    assert {frame: r.file for frame, r in result.readings.items()} == {
        4: "annotator_a/annotation.json",
        2: "annotator_a/run7_frame_0002.json",
        5: "annotator_a/frame_0003.json",
    }


def test_frame_names_of_an_image_folder_win_over_numbers(case):
    names = ["img_10.png", "img_20.png", "img_30.jpg"]
    write(case, "a.json", [point_shape(5, 5)], image_path="../frames/img_20.png")
    write(case, "b.json", [point_shape(5, 5)], image_path="../frames/img_30.png")  # converted to PNG for labelling
    write(case, "c.json", [point_shape(5, 5)], image_path="../frames/frame_0000.png")  # not a frame name
    result = read(case, frames=3, frame_names=names)
    assert {frame: r.file for frame, r in result.readings.items()} == {
        1: "annotator_a/a.json",
        2: "annotator_a/b.json",
        0: "annotator_a/c.json",
    }


def test_no_frame_index_anywhere_is_a_problem(case):
    write(case, "annotation.json", [point_shape(5, 5)], image_path="image.png")
    message = only_problem(read(case), "annotator_a/annotation.json")
    assert "no frame index" in message and "image.png" in message


def test_second_file_for_a_frame_is_a_problem_naming_both_in_natural_order(case):
    write(case, "x_10.json", [point_shape(5, 5)], image_path="../frames/frame_0003.png")
    write(case, "x_2.json", [point_shape(9, 9)], image_path="../frames/frame_0003.png")
    result = read(case)
    assert result.readings[3].file == "annotator_a/x_2.json"
    message = only_problem(result, "annotator_a/x_10.json")
    assert "frame 3" in message and "annotator_a/x_2.json" in message


def test_frame_outside_the_sequence_is_a_problem(case):
    write(case, "frame_0120.json", [point_shape(5, 5)], image_path="../frames/frame_0120.png")
    result = read(case)
    assert result.readings == {}
    assert only_problem(result, "annotator_a/frame_0120.json") == "frame 120 is outside the sequence (frames 0..5)"


# --- bad files ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "content, expected",
    [
        ("{not json", "not valid JSON"),
        ("", "empty file"),
        ("  \n", "empty file"),
        (b"\xff\xfe{\x00}\x00", "not UTF-8"),
        ("[1, 2]", "must be a JSON object, got a list"),
        ('"tip"', "must be a JSON object, got a string"),
        (labelme_json([])[:-1] + ', "imagePath": 5}', "'imagePath' must be a string"),
        (json.dumps({"shapes": [], "imageHeight": HEIGHT, "imageWidth": WIDTH}), "missing key 'imagePath'"),
        (json.dumps({"imagePath": "frame_0001.png", "imageHeight": HEIGHT, "imageWidth": WIDTH}), "missing key 'shapes'"),
        (json.dumps({"imagePath": "frame_0001.png", "imageHeight": HEIGHT, "shapes": []}), "missing key 'imageWidth'"),
        (labelme_json({"label": "tip"}), "'shapes' must be a list"),
        (labelme_json(["tip"]), "shape 1 must be an object"),
        (labelme_json([], imageHeight="48"), "'imageHeight' must be a positive integer"),
        (labelme_json([], imageData=12), "'imageData' must be base64 text"),
        (labelme_json([], imageData="bm90IGFuIGltYWdl"), "imageData does not decode as an image"),
        (labelme_json([], imageHeight=480), "imageHeight 480 does not match the sequence (48)"),
        (labelme_json([], imageWidth=640), "imageWidth 640 does not match the sequence (64)"),
        (labelme_json([tip_rectangle([[1, 1], [1, 9]])]), "rectangle has zero area"),
        (labelme_json([tip_rectangle([[1, 1]])]), "a rectangle needs 2 corners"),
        (labelme_json([tip_rectangle([[1, True], [5, 9]])]), "coordinate True is not a number"),
        (labelme_json([tip_rectangle([[1, "3"], [5, 9]])]), "coordinate '3' is not a number"),
        (labelme_json([tip_rectangle([[1, 1], [5, float("nan")]])]), "coordinate nan is not a finite number"),
        (labelme_json([tip_rectangle([[1, 1], [float("inf"), 9]])]), "coordinate inf is not a finite number"),
        (labelme_json([tip_rectangle([[1, 1], [1e9, 9]])]), "far outside the 64x48 image"),
        (labelme_json([tip_rectangle([[-700, 1], [5, 9]])]), "far outside the 64x48 image"),
        (labelme_json([{**tip_rectangle([[5, 5], [5, 5]]), "shape_type": "circle"}]), "circle has zero radius"),
    ],
)
def test_each_bad_file_is_a_problem_naming_it_and_the_job_goes_on(case, content, expected):
    write_raw(case, "frame_0001.json", content)
    write(case, "frame_0002.json", [point_shape(20, 20)])
    result = read(case)
    message = only_problem(result, "annotator_a/frame_0001.json")
    assert expected in message
    assert list(result.readings) == [2]


def test_wrong_image_size_has_the_contract_message(case):
    write(case, "frame_0031.json", [point_shape(20, 20)], height=480, width=WIDTH)
    result = read(case, frames=40)
    assert result.problems[0].to_dict() == {
        "file": "annotator_a/frame_0031.json",
        "message": "imageHeight 480 does not match the sequence (48)",
    }
    assert result.readings == {}


def test_embedded_image_of_another_size_than_declared_is_a_problem(case):
    import base64

    document = json.loads(labelme_json([]))
    document["imageData"] = base64.b64encode(png_bytes(height=20, width=WIDTH)).decode()
    write_raw(case, "frame_0001.json", json.dumps(document))
    assert "imageHeight 48 does not match the embedded imageData (20)" in only_problem(read(case), "annotator_a/frame_0001.json")


def test_single_file_reader_raises_a_typed_error_naming_the_file(case):
    path = write_raw(case, "frame_0001.json", "{oops")
    with pytest.raises(BadInputError) as error:
        read_labelme_file(path)
    assert error.value.where == str(path)
    assert str(error.value).startswith("not valid JSON") and str(path) in str(error.value)


def test_labelme_style_nan_is_rejected_even_though_python_json_accepts_it(case):
    text = labelme_json([tip_rectangle([[1, 1], [5, 9]])]).replace("9]]", "NaN]]")
    write_raw(case, "frame_0001.json", text)
    assert "not a finite number" in only_problem(read(case), "annotator_a/frame_0001.json")


def test_hidden_and_non_json_files_are_skipped(case):
    write(case, "frame_0001.json", [point_shape(20, 20)])
    write_raw(case, "._frame_0001.json", b"\x00\x05\x16\x07 macOS metadata")
    write_raw(case, "notes.txt", "not an annotation")
    (case / "annotator_a" / "sub").mkdir()
    write(case, "sub/frame_0002.json", [point_shape(20, 20)])
    result = read(case)
    assert result.problems == [] and list(result.readings) == [1]


def test_a_fifo_named_json_does_not_hang_the_job(case):
    os.mkfifo(case / "annotator_a" / "frame_0001.json")
    assert only_problem(read(case), "annotator_a/frame_0001.json") == "not a regular file"


# --- path safety ---------------------------------------------------------------------------------------
@pytest.fixture
def secret(case: Path) -> Path:
    """A real, readable frame outside the case folder: a reader that follows paths would use it."""
    secret = case.parent / "secret"
    secret.mkdir()
    (secret / "frame_0003.png").write_bytes(png_bytes())
    (secret / "frame_0003.json").write_text(labelme_json([tip_rectangle([[1, 1], [9, 9]])], image_path="frame_0003.png"))
    return secret


@pytest.mark.parametrize(
    "image_path, expected",
    [
        ("../../secret/frame_0003.png", "leads outside the annotator folder's parent"),
        ("../frames/../../secret/frame_0003.png", "leads outside"),
        ("..\\..\\secret\\frame_0003.png", "leads outside"),
        ("../../etc/passwd", "leads outside"),
        ("/etc/passwd", "is an absolute path"),
        ("SECRET_ABSOLUTE", "is an absolute path"),
        ("C:\\x.png", "is an absolute path"),
        ("C:x.png", "is an absolute path"),
        ("\\\\server\\share\\frame_0003.png", "is an absolute path"),
        ("\\frames\\frame_0003.png", "is an absolute path"),
        ("file:///etc/passwd", "is an absolute path"),
    ],
)
def test_image_paths_that_leave_the_parent_are_rejected_without_opening_anything(case, secret, image_path, expected):
    if image_path == "SECRET_ABSOLUTE":
        image_path = str(secret / "frame_0003.png")
    path = write_raw(case, "frame_0001.json", labelme_json([tip_rectangle([[1, 1], [9, 9]])], image_path=image_path))
    if image_path.startswith(("../../secret", str(secret))):
        # The sentinel is real: labelme's own loader follows this path and reads the secret frame.
        assert LabelFile(str(path)).image_data == (secret / "frame_0003.png").read_bytes()
    result, opened = recording_opens(read, case)
    assert result.readings == {}  # not even the frame number of the name is used
    message = only_problem(result, "annotator_a/frame_0001.json")
    assert expected in message and repr(image_path) in message
    assert opened == [str(case / "annotator_a" / "frame_0001.json")]


def test_safe_files_open_only_the_json_never_the_image(case):
    write(case, "frame_0001.json", [point_shape(5, 5)])
    write(case, "frame_0002.json", [point_shape(5, 5)], image_path="frames_elsewhere/../frame_0002.png")
    result, opened = recording_opens(read, case)
    assert result.problems == [] and sorted(result.readings) == [1, 2]
    assert sorted(opened) == [str(case / "annotator_a" / f"frame_000{i}.json") for i in (1, 2)]


def test_symlinked_json_pointing_outside_is_rejected_unread(case, secret):
    (case / "annotator_a" / "frame_0003.json").symlink_to(secret / "frame_0003.json")
    (case / "annotator_a" / "frame_0004.json").symlink_to("../../secret/frame_0003.json")
    (case / "secret_link").symlink_to(secret)
    (case / "annotator_a" / "frame_0005.json").symlink_to("../secret_link/frame_0003.json")
    result, opened = recording_opens(read, case)
    assert result.readings == {}
    assert [p.file for p in result.problems] == [f"annotator_a/frame_000{i}.json" for i in (3, 4, 5)]
    assert all("symlink" in p.message and "outside" in p.message for p in result.problems)
    assert not any(str(secret) in name for name in opened), opened


def test_symlinked_json_inside_the_parent_is_read(case):
    (case / "shared_labels").mkdir()
    write_labelme_file(case / "shared_labels" / "frame_0002.json", image_path="../frames/frame_0002.png",
                       height=HEIGHT, width=WIDTH, shapes=[point_shape(20, 20)])
    (case / "annotator_a" / "frame_0002.json").symlink_to("../shared_labels/frame_0002.json")
    result = read(case)
    assert result.problems == []
    assert result.readings[2].file == "annotator_a/frame_0002.json"
    assert result.readings[2].box == Box(14, 14, 26, 26)


# --- folders --------------------------------------------------------------------------------------
def test_missing_folder_stops_the_job_with_a_typed_error(tmp_path):
    with pytest.raises(BadInputError) as error:
        read_annotator_folder(tmp_path / "nope", frames=3, height=HEIGHT, width=WIDTH)
    assert str(error.value) == f"annotator folder does not exist ({tmp_path / 'nope'})"
    (tmp_path / "file.json").write_text("{}")
    with pytest.raises(BadInputError, match="is not a folder"):
        read_annotator_folder(tmp_path / "file.json", frames=3, height=HEIGHT, width=WIDTH)


def test_empty_folder_has_no_readings_and_says_so(case):
    result = read(case)
    assert result.readings == {}
    assert [(p.file, p.message) for p in result.problems] == [
        ("annotator_a/", "the annotator folder holds no LabelMe (.json) file")]
    assert result.folder == case / "annotator_a"


# --- older and foreign spellings of the format -------------------------------------------------
def test_byte_order_mark_and_old_files_without_shape_type_are_read(case):
    old_polygon = {"label": "tip", "points": [[10, 10], [20, 12], [14, 25]], "line_color": None, "fill_color": None}
    write_raw(case, "frame_0001.json", b"\xef\xbb\xbf" + labelme_json([old_polygon]).encode())
    result = read(case)
    assert result.problems == []
    assert result.readings[1].box == Box(10, 10, 20, 25)


def test_size_is_taken_from_embedded_image_data_when_not_declared(case):
    import base64

    document = {"shapes": [], "imagePath": "frame_0001.png", "imageData": base64.b64encode(png_bytes()).decode()}
    write_raw(case, "frame_0001.json", json.dumps(document))
    write_raw(case, "frame_0002.json", json.dumps({**document, "imageData": base64.b64encode(png_bytes(20, 20)).decode()}))
    result = read(case)
    assert list(result.readings) == [1]
    assert only_problem(result, "annotator_a/frame_0002.json") == (
        "imageHeight 20 does not match the sequence (48); imageWidth 20 does not match the sequence (64)")
