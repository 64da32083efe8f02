"""Annotator folders an adversary (or an accident) would hand over, through ``tiptrack reconcile``
and ``tiptrack import``: copies of the other reader's files, numbers no reader writes, names
that would rewrite a terminal, labelme 3 files, a read-only workspace."""

from __future__ import annotations

import json
import os
import shutil

import pytest

from annotations.store import Workspace
from app.cli import main
from labelled_case import BOX, FRAMES, SIZE, save_labelme, write_case
from read_only import read_only


def reconcile(case, out):
    return main(["reconcile", str(case["sequence"]), "--a", str(case["a"]), "--b", str(case["b"]), "--json", str(out)])


def import_case(workspace, case, *options):
    return main(["import", str(workspace), "--sequence", str(case["sequence"]), "--a", str(case["a"]),
                 "--b", str(case["b"]), "--case", "run1", *options])


def every_frame_read_by_a(root):
    """A case where A drew a tip on every frame, and B's folder is still empty."""
    case = write_case(root, a_boxes={frame: BOX.translated(frame, 0) for frame in range(FRAMES)}, b_boxes={})
    shutil.rmtree(case["b"], ignore_errors=True)
    case["b"].mkdir()
    return case


@pytest.mark.parametrize("how", ["symlink", "relative_symlink", "hard_link", "copy"])
def test_a_folder_of_the_other_readers_files_is_one_reader(tmp_path, capsys, how):
    case = every_frame_read_by_a(tmp_path / "case")
    for source in sorted(case["a"].glob("*.json")):
        target = case["b"] / source.name
        if how == "symlink":
            target.symlink_to(source)
        elif how == "relative_symlink":
            target.symlink_to(os.path.join("..", "annotator_a", source.name))
        elif how == "hard_link":
            os.link(source, target)
        else:
            shutil.copyfile(source, target)
    assert reconcile(case, tmp_path / "out.json") == 0
    result = json.loads((tmp_path / "out.json").read_text())
    assert result["summary"]["confirmed"] == 0 and result["summary"]["single_a"] == FRAMES
    assert all("copied_reading" in decision["flags"] for decision in result["decisions"])
    assert [p["frame"] for p in result["problems"]] == list(range(FRAMES))
    assert "not a second reading" in capsys.readouterr().err

    assert import_case(tmp_path / "ws", case) == 0
    with Workspace.open(tmp_path / "ws") as workspace:
        states = workspace.frame_states("run1")
        assert [s.status for s in states] == ["single_a"] * FRAMES
        assert all("copied_reading" in s.flags and s.severity >= 95 for s in states)
        # Neither annotator may confirm it; a third person, as second reader, may.
        from annotations.errors import BadInputError

        for annotator in ("annotator_a", "annotator_b"):
            with pytest.raises(BadInputError, match="cannot confirm"):
                workspace.decide("run1", 0, annotator, "confirm")
        assert workspace.decide("run1", 0, "dr_c", "confirm").status == "second_reader"


def test_two_independent_no_tip_files_may_be_byte_identical(tmp_path):
    """labelme writes the same bytes for "no tip" on the same frame: that is two readers agreeing."""
    case = write_case(tmp_path / "case")
    assert (case["a"] / "frame_0004.json").read_bytes() == (case["b"] / "frame_0004.json").read_bytes()
    assert reconcile(case, tmp_path / "out.json") == 0
    result = json.loads((tmp_path / "out.json").read_text())
    assert result["decisions"][4]["status"] == "confirmed_absent" and result["problems"] == []


def write_raw(folder, name, document) -> None:
    (folder / name).write_text(document if isinstance(document, str) else json.dumps(document), encoding="utf-8")


def labelme_document(frame, points, **top):
    document = {"version": "5.5.0", "flags": {}, "imagePath": f"../frames/frame_{frame:04d}.png", "imageData": None,
                "imageHeight": SIZE, "imageWidth": SIZE,
                "shapes": [{"label": "tip", "points": points, "shape_type": "rectangle", "flags": {}}]}
    document.update(top)
    return document


def test_numbers_no_reader_writes_are_a_problem_of_their_file_and_the_import_goes_on(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    huge = "9" * 400
    write_raw(case["b"], "frame_0002.json",
              json.dumps(labelme_document(2, [[0, 0], [1, 1]])).replace("[[0, 0], [1, 1]]", f"[[{huge}, 1], [5, 5]]"))
    write_raw(case["b"], "frame_0005.json", json.dumps(labelme_document(5, [[1, 1], [9, 9]])).replace(
        f'"imageHeight": {SIZE}', f'"imageHeight": {"7" * 5000}'))
    long_name = "9" * 5000
    write_raw(case["a"], "frame_0005.json", labelme_document(5, [[1, 1], [9, 9]], imagePath=f"../frames/f{long_name}.png"))
    for command in (lambda: reconcile(case, tmp_path / "out.json"), lambda: import_case(tmp_path / "ws", case)):
        assert command() == 0
        err = capsys.readouterr().err
        assert "Traceback" not in err
        assert "frame_0002.json" in err and "too large" in err
        assert err.count("annotator_b/frame_0005.json") == 1
    result = json.loads((tmp_path / "out.json").read_text())
    assert {p["file"] for p in result["problems"]} == {"annotator_b/frame_0002.json", "annotator_b/frame_0005.json"}
    assert result["decisions"][0]["status"] == "confirmed"  # the other files are read as before
    # A number of 5000 digits in imagePath is no frame index; the file's own name gives the frame.
    assert result["decisions"][5]["status"] == "single_a"
    with Workspace.open(tmp_path / "ws") as workspace:
        assert workspace.frame_state("run1", 0).status == "confirmed"


def test_file_names_with_control_characters_are_shown_escaped(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    for name in ("frame_0002\n.json", "frame_\x1b[31m0003.json"):
        write_raw(case["b"], name, "not json")
    assert reconcile(case, tmp_path / "out.json") == 0
    err = capsys.readouterr().err
    assert "\x1b" not in err and "frame_0002\n" not in err
    assert "frame_0002\\n.json" in err and "frame_\\x1b[31m0003.json" in err
    assert all(line.startswith("tiptrack: warning: ") for line in err.strip().splitlines())
    files = {p["file"] for p in json.loads((tmp_path / "out.json").read_text())["problems"]}
    assert files == {"annotator_b/frame_0002\n.json", "annotator_b/frame_\x1b[31m0003.json"}  # JSON keeps the name


def test_labelme_3_files_are_read_with_the_frame_size_of_the_sequence(tmp_path):
    """labelme 3.x: no imageHeight/imageWidth, no imageData, rectangles as four points without shape_type."""
    case = write_case(tmp_path / "case")
    for path in case["a"].glob("*.json"):
        path.unlink()
    for frame, box in {0: BOX, 1: BOX, 2: BOX, 4: None}.items():
        shapes = [] if box is None else [{
            "label": "tip", "line_color": None, "fill_color": None,
            "points": [[box.x1, box.y1], [box.x2, box.y1], [box.x2, box.y2], [box.x1, box.y2]],
        }]
        write_raw(case["a"], f"frame_{frame:04d}.json", {
            "flags": {}, "shapes": shapes, "lineColor": [0, 255, 0, 128], "fillColor": [255, 0, 0, 128],
            "imagePath": f"../frames/frame_{frame:04d}.png", "imageData": None,
        })
    assert reconcile(case, tmp_path / "out.json") == 0
    result = json.loads((tmp_path / "out.json").read_text())
    assert result["problems"] == []
    assert [d["status"] for d in result["decisions"]] == ["confirmed", "disagreement", "single_a", "single_b",
                                                          "confirmed_absent", "unlabeled"]
    assert result["decisions"][0]["a"] == BOX.as_list()


def test_a_read_only_workspace_is_one_line_and_changes_nothing(tmp_path, capsys):
    case = write_case(tmp_path / "case")
    assert import_case(tmp_path / "ws", case) == 0
    save_labelme(case["b"], 1, BOX.translated(0.5, 0))  # B corrects frame 1: the re-import must write
    database = tmp_path / "ws" / "tiptrack.sqlite"
    with Workspace.open(tmp_path / "ws") as workspace:
        before = workspace.row_counts()
    capsys.readouterr()
    with read_only(database):
        assert import_case(tmp_path / "ws", case) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("tiptrack: error: cannot save to the workspace (attempt to write a "
                                               "readonly database)")
    with Workspace.open(tmp_path / "ws") as workspace:
        assert workspace.row_counts() == before
