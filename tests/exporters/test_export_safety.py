"""``tiptrack export`` never writes over what it exports from, ``--overwrite`` removes only an
earlier export, and ``--deidentify`` drops free text (the probes of an adversarial user)."""

from __future__ import annotations

import json
import os

import pytest

from annotations.store import Workspace
from app.cli import main
from tests.exporters.test_export_command import CASE, workspace  # noqa: F401 (the fixture)


def snapshot(*folders):
    """Every file under the folders, with its bytes: what must survive a refused export."""
    found = {}
    for folder in folders:
        for path in sorted(folder.rglob("*")):
            if path.is_file() and not path.name.endswith(("-wal", "-shm")):
                found[path] = path.read_bytes()
    return found


@pytest.fixture
def layout(workspace, tmp_path):  # noqa: F811
    source = tmp_path / "Zyxwvut_Quentinius"
    with Workspace.open(workspace) as opened:
        info = opened.case(CASE)
    return {"workspace": workspace, "case_dir": source, "sequence": info.sequence_path, "a": source / "annotator_a",
            "b": source / "annotator_b", "database": workspace / "tiptrack.sqlite"}


def refused(capsys, argv, expected):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("tiptrack: error: ") and err.count("\n") == 1 and expected in err, err
    return err


@pytest.mark.parametrize("target", [
    ("--zip", "database"),        # the probe: the zip would replace tiptrack.sqlite
    ("--out", "workspace"),       # the probe: --out WS --overwrite would delete the workspace
    ("--out", "case_dir"),        # the probe: the case's source folder, run and both annotators inside
    ("--out", "a"),
    ("--out", "a/inside"),
    ("--out", "sequence"),
    ("--zip", "sequence"),
    ("--zip", "b/export.zip"),
    ("--out", "workspace/inside"),
    ("--out", "/"),
])
def test_an_export_over_its_own_sources_is_refused_and_changes_nothing(layout, tmp_path, capsys, target):
    option, where = target
    destination = where if where == "/" else (str(layout[where.split("/")[0]]) + where[len(where.split("/")[0]):])
    before = snapshot(layout["workspace"], layout["case_dir"])
    argv = ["export", str(layout["workspace"]), "--format", "coco", "--overwrite"]
    argv += ["--out", destination] if option == "--out" else ["--out", str(tmp_path / "export"), "--zip", destination]
    err = refused(capsys, argv, "an export never writes over what it exports from")
    assert option in err
    assert snapshot(layout["workspace"], layout["case_dir"]) == before
    assert not (tmp_path / "export").exists()
    with Workspace.open(layout["workspace"]) as opened:
        assert opened.frame_state(CASE, 1).decided_by == "Pemberwick"


def test_links_to_the_sources_are_refused(layout, tmp_path, capsys):
    link = tmp_path / "looks_elsewhere"
    link.symlink_to(layout["workspace"], target_is_directory=True)
    refused(capsys, ["export", str(layout["workspace"]), "--format", "coco", "--out", str(link), "--overwrite"],
            "is the workspace")
    hard = tmp_path / "export.zip"
    os.link(layout["database"], hard)
    refused(capsys, ["export", str(layout["workspace"]), "--format", "coco", "--out", str(tmp_path / "e"),
                     "--zip", str(hard)], "--zip is a link to the workspace")
    assert not (tmp_path / "e").exists()


def test_overwrite_replaces_an_earlier_export_and_nothing_else(layout, tmp_path, capsys):
    out = tmp_path / "export"
    argv = ["export", str(layout["workspace"]), "--format", "coco", "--out", str(out)]
    assert main(argv) == 0
    assert main(argv + ["--overwrite"]) == 0  # an earlier export, as it was written
    notes = out / "annotations" / "my_notes.txt"
    notes.write_text("mine")
    capsys.readouterr()
    refused(capsys, argv + ["--overwrite"], "'annotations/my_notes.txt' is not one of its files")
    assert notes.read_text() == "mine" and (out / "manifest.json").exists()
    notes.unlink()
    assert main(argv + ["--overwrite"]) == 0

    other = tmp_path / "holiday_photos"
    other.mkdir()
    (other / "beach.jpg").write_bytes(b"jpeg")
    capsys.readouterr()
    refused(capsys, ["export", str(layout["workspace"]), "--format", "coco", "--out", str(other), "--overwrite"],
            "no tiptrack manifest.json")
    assert (other / "beach.jpg").read_bytes() == b"jpeg"
    (other / "manifest.json").write_text(json.dumps({"tool": "someone else", "files": {}}))
    refused(capsys, ["export", str(layout["workspace"]), "--format", "coco", "--out", str(other), "--overwrite"],
            "no tiptrack manifest.json")
    assert sorted(p.name for p in other.iterdir()) == ["beach.jpg", "manifest.json"]


FREE_TEXT = "born 1961-04-02, lives at 14 Rue des Tanneurs, seen at Clinique Sainte-Odile"


@pytest.mark.parametrize("format_name", ["coco", "labelme"])
def test_deidentify_drops_free_text_unless_kept(layout, tmp_path, capsys, format_name):
    with Workspace.open(layout["workspace"]) as opened:
        opened.decide(CASE, 1, "Pemberwick", "accept_a", reason=f"A is right; {FREE_TEXT}")
    pieces = ("1961-04-02", "Rue des Tanneurs", "Sainte-Odile")

    plain = tmp_path / "plain"
    assert main(["export", str(layout["workspace"]), "--format", format_name, "--out", str(plain)]) == 0
    assert "Rue des Tanneurs" in (plain / "decisions.csv").read_text()  # the check can fail

    clean = tmp_path / "clean"
    assert main(["export", str(layout["workspace"]), "--format", format_name, "--out", str(clean), "--deidentify"]) == 0
    assert "free text dropped" in capsys.readouterr().out
    for path in clean.rglob("*"):
        if path.is_file():
            assert not any(piece.encode() in path.read_bytes() for piece in pieces), path
    manifest = json.loads((clean / "manifest.json").read_text())
    assert manifest["options"]["free_text"] == "dropped"

    kept = tmp_path / "kept"
    assert main(["export", str(layout["workspace"]), "--format", format_name, "--out", str(kept), "--deidentify",
                 "--keep-free-text"]) == 0
    assert "Rue des Tanneurs" in (kept / "decisions.csv").read_text()  # kept, scrubbed of the header's values only
    assert json.loads((kept / "manifest.json").read_text())["options"]["free_text"] == "scrubbed"
    assert json.loads((plain / "manifest.json").read_text())["options"]["free_text"] == "kept"

    refused(capsys, ["export", str(layout["workspace"]), "--format", format_name, "--out", str(tmp_path / "x"),
                     "--keep-free-text"], "--keep-free-text goes with --deidentify")
