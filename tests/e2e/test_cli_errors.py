"""Every sub-command against the contract's conventions (../shared/cli-contract.md),
through real ``python -m app`` subprocesses:

* ``--help`` exits 0 and describes every option;
* bad input (missing or malformed files, a garbage DICOM, an unknown option value, a bad
  ``--init``) exits 2 with exactly one line ``tiptrack: error: WHAT (WHERE)`` on stderr and
  no traceback;
* JSON a command writes is UTF-8 and appears atomically: a failed command leaves no OUT
  file (and an existing one untouched), a successful one replaces OUT by rename.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from app.cli import build_parser, main
from tests.e2e.cli_helpers import REPO, assert_one_error_line, read_json, tiptrack

COMMANDS_DIR = REPO / "app" / "commands"


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


SUBCOMMANDS = _subcommands()


# --- discovery and help ---------------------------------------------------------------
def test_every_command_module_is_discovered():
    """Every module in app/commands is a command `tiptrack --help` lists (one without NAME or run is skipped silently)."""
    for path in sorted(COMMANDS_DIR.glob("*.py")):
        if path.stem.startswith("_"):
            continue
        module = importlib.import_module(f"app.commands.{path.stem}")
        assert hasattr(module, "NAME") and hasattr(module, "run") and hasattr(module, "add_arguments"), \
            f"app/commands/{path.name} is not a command module (NAME, add_arguments, run)"
        assert module.NAME in SUBCOMMANDS, f"app/commands/{path.name} ({module.NAME}) is not offered"
    listed = tiptrack("--help").stdout
    for name in SUBCOMMANDS:
        assert re.search(rf"^\s+{re.escape(name)}\s", listed, re.MULTILINE), f"`tiptrack --help` does not list {name}"


def test_contract_commands_exist():
    for name in ("info", "reconcile", "track", "import", "propose", "serve", "demo", "export", "stream"):
        assert name in SUBCOMMANDS, f"the contract's `tiptrack {name}` is missing"


CONTRACT_OPTIONS = {
    "info": ["--json"],
    "reconcile": ["--a", "--b", "--json", "--label", "--max-center-mm", "--max-center-px", "--min-iou", "--pixel-spacing-mm"],
    "track": ["--init", "--json", "--start-frame", "--tracker", "--weights", "--device"],
    "import": ["--sequence", "--a", "--b", "--case"],
    "propose": ["--case"],
    "serve": ["--host", "--port"],
    "demo": ["--port"],
    "export": ["--format", "--out", "--deidentify", "--include-unconfirmed"],
    "stream": ["--init", "--publish", "--fps", "--rgb-preprocess", "--tracker", "--weights"],
}


@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_help_describes_every_option(name, capsys):
    """``tiptrack NAME --help`` exits 0 and shows every option with its help text (in-process: argparse's exit)."""
    parser = SUBCOMMANDS[name]
    with pytest.raises(SystemExit) as exited:
        main([name, "--help"])
    assert exited.value.code in (0, None)
    shown = capsys.readouterr()
    assert shown.err == ""
    text = " ".join(shown.out.split())
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        label = action.option_strings[0] if action.option_strings else action.metavar or action.dest
        assert action.help and action.help != argparse.SUPPRESS and len(action.help.split()) >= 2, \
            f"tiptrack {name}: {label} has no help text"
        for option in action.option_strings:
            assert option in shown.out, f"tiptrack {name} --help does not show {option}"
        first_words = " ".join(action.help.split()[:3]).replace("%%", "%")
        if "%(" not in first_words:
            assert first_words in text, f"tiptrack {name} --help does not describe {label}"
    offered = {option for action in parser._actions for option in action.option_strings}
    missing = [option for option in CONTRACT_OPTIONS.get(name, []) if option not in offered]
    assert not missing, f"tiptrack {name} lacks the contract's options {missing}"


def test_help_in_a_real_process():
    done = tiptrack("track", "--help")
    assert done.stderr == "" and "--init" in done.stdout and "--start-frame" in done.stdout


def test_unknown_command_and_option_are_one_line_errors():
    assert_one_error_line(tiptrack("frobnicate", expect=None), where="command line")
    bare = tiptrack(expect=None)  # no command: the help on stdout, the error on stderr
    assert_one_error_line(bare, where="command line")
    assert "COMMAND" in bare.stdout
    assert_one_error_line(tiptrack("info", "x.dcm", "--no-such-option", expect=None), where="command line")


# --- fixtures: a tiny dataset, a workspace and broken files -----------------------------
@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("cli-errors")
    tiptrack("synth", root / "data", "--cases", 1, "--frames", 6, "--size", 64, "--seed", 1)
    case = root / "data" / "case_000"
    workspace = root / "workspace"
    tiptrack("import", workspace, "--sequence", case / "run.dcm", "--a", case / "annotator_a", "--b", case / "annotator_b")
    trainable, untrainable = _got10k_folder(root / "got10k_two", labelled=4), _got10k_folder(root / "got10k_one", labelled=1)
    bad = root / "bad"
    bad.mkdir()
    (bad / "garbage.dcm").write_bytes(b"this is not a DICOM file at all\n" * 8)
    (bad / "random.dcm").write_bytes(os.urandom(3000))
    # A DICOM preamble and magic, then a header cut off in its first element.
    (bad / "truncated.dcm").write_bytes(b"\0" * 128 + b"DICM" + b"\x02\x00\x10\x00UI\x14\x00" + b"1.2.840")
    (bad / "empty.dcm").write_bytes(b"")
    (bad / "empty_folder").mkdir()
    (bad / "notes.txt").write_text("not a sequence", encoding="utf-8")
    (bad / "bogus.pt").write_bytes(b"not a torch file")
    (bad / "a_file").write_text("a file where a folder should be", encoding="utf-8")
    return {"root": root, "case": case, "run": case / "run.dcm", "a": case / "annotator_a", "b": case / "annotator_b",
            "workspace": workspace, "trainable": trainable, "untrainable": untrainable, "bad": bad, "out": root / "out"}


def _got10k_folder(root: Path, labelled: int, frames: int = 4) -> Path:
    """A GOT-10k-style folder by hand: one sequence of noise frames, ``labelled`` of them with a box."""
    from PIL import Image

    sequence = root / "seq_001"
    sequence.mkdir(parents=True)
    rng = np.random.default_rng(0)
    for index in range(frames):
        Image.fromarray(rng.integers(0, 255, (64, 64), dtype=np.uint8)).save(sequence / f"{index + 1:08d}.png")
    (sequence / "groundtruth.txt").write_text("".join("20,20,10,10\n" for _ in range(labelled)), encoding="utf-8")
    return root


def expand(args, files):
    """Fill {name} placeholders from ``files``."""
    return [str(a).format(**{k: str(v) for k, v in files.items()}) for a in args]


BOX = "10,10,22,22"

# (command line, the text WHERE must contain (None: only the form is checked))
BAD_INPUT = [
    # info
    (["info", "{bad}/missing.dcm", "--json", "{out}/info.json"], "missing.dcm"),
    (["info", "{bad}/garbage.dcm", "--json", "{out}/info.json"], "garbage.dcm"),
    (["info", "{bad}/truncated.dcm", "--json", "{out}/info.json"], "truncated.dcm"),
    (["info", "{bad}/empty.dcm", "--json", "{out}/info.json"], "empty.dcm"),  # a transfer that wrote nothing
    (["info", "{bad}/empty_folder", "--json", "{out}/info.json"], "empty_folder"),
    (["info", "{bad}/notes.txt", "--json", "{out}/info.json"], "notes.txt"),
    (["info", "{run}", "--pixel-spacing-mm", "-1", "--json", "{out}/info.json"], "--pixel-spacing-mm"),
    # reconcile
    (["reconcile", "{bad}/garbage.dcm", "--a", "{a}", "--b", "{b}", "--json", "{out}/rec.json"], "garbage.dcm"),
    (["reconcile", "{run}", "--a", "{bad}/no_such_folder", "--b", "{b}", "--json", "{out}/rec.json"], "no_such_folder"),
    (["reconcile", "{run}", "--a", "{a}", "--b", "{bad}/a_file", "--json", "{out}/rec.json"], "a_file"),
    (["reconcile", "{run}", "--a", "{a}", "--b", "{b}", "--min-iou", "2", "--json", "{out}/rec.json"], None),
    (["reconcile", "{run}", "--a", "{a}", "--b", "{a}/", "--json", "{out}/rec.json"], "annotator_a"),  # one reader twice
    # import
    (["import", "{root}/ws_new", "--sequence", "{bad}/garbage.dcm", "--a", "{a}", "--b", "{b}"], "garbage.dcm"),
    (["import", "{bad}/a_file", "--sequence", "{run}", "--a", "{a}", "--b", "{b}"], "a_file"),
    (["import", "{root}/ws_new", "--sequence", "{run}", "--a", "{a}", "--b", "{a}"], "annotator_a"),
    # track
    (["track", "{bad}/garbage.dcm", "--init", BOX, "--tracker", "ncc", "--json", "{out}/track.json"], "garbage.dcm"),
    (["track", "{run}", "--init", BOX, "--tracker", "nope", "--json", "{out}/track.json"], "--tracker"),
    (["track", "{run}", "--init", "1,2,3", "--tracker", "ncc", "--json", "{out}/track.json"], "--init"),
    (["track", "{run}", "--init", "22,22,10,10", "--tracker", "ncc", "--json", "{out}/track.json"], "--init"),
    (["track", "{run}", "--init", "500,500,520,520", "--tracker", "ncc", "--json", "{out}/track.json"], "--init"),
    (["track", "{run}", "--init", BOX, "--tracker", "ncc", "--start-frame", "6", "--json", "{out}/track.json"], "--start-frame"),
    (["track", "{run}", "--init", BOX, "--weights", "{bad}/bogus.pt", "--json", "{out}/track.json"], "bogus.pt"),
    # propose
    (["propose", "{bad}/empty_folder", "--tracker", "ncc"], "empty_folder"),
    (["propose", "{workspace}", "--tracker", "ncc", "--case", "no_such_case"], None),
    # export
    (["export", "{workspace}", "--format", "nope", "--out", "{out}/export"], None),
    (["export", "{bad}/empty_folder", "--format", "coco", "--out", "{out}/export"], "empty_folder"),
    (["export", "{workspace}", "--format", "coco", "--out", "{bad}/a_file"], "a_file"),
    # an output that cannot be written
    (["info", "{run}", "--json", "{bad}/empty_folder"], "empty_folder"),
    (["track", "{run}", "--init", BOX, "--tracker", "ncc", "--json", "{bad}/empty_folder"], "empty_folder"),
    (["bench", "{root}/data", "--trackers", "ncc", "--out", "{bad}/a_file"], "a_file"),
    (["stream", "{run}", "--init", BOX, "--publish", "tcp://127.0.0.1:1", "--tracker", "ncc",
      "--stats-json", "{bad}/empty_folder"], "empty_folder"),
    # report, bench, synth
    (["report", "{bad}/empty_folder", "--out", "{out}/report"], "empty_folder"),
    (["bench", "{bad}/no_such_folder", "--trackers", "ncc", "--out", "{out}/bench"], "no_such_folder"),
    (["bench", "{root}/data", "--trackers", "nope", "--out", "{out}/bench"], "--trackers"),
    (["synth", "{out}/synth", "--cases", "0"], None),
    # train, export-model
    (["train", "--out", "{out}/train", "--data", "{trainable}", "--config", "nonsense", "--epochs", "1"], "--config"),
    (["train", "--out", "{out}/train", "--data", "{untrainable}", "--epochs", "1", "--no-progress"], "got10k_one"),
    (["train", "--out", "{out}/train", "--data", "{trainable}", "--resume", "{bad}/bogus.pt", "--epochs", "1",
      "--no-progress"], "bogus.pt"),
    (["export-model", "--onnx", "{bad}/no_such_folder/tracker.onnx", "--weights", "{bad}/bogus.pt"], "no_such_folder"),
    (["export-model", "--onnx", "{out}/tracker.onnx", "--weights", "{bad}/bogus.pt"], "bogus.pt"),
    (["export-model", "--onnx", "{bad}/empty_folder", "--no-verify"], "empty_folder"),
    (["train", "--out", "{bad}/a_file", "--data", "{trainable}", "--epochs", "1", "--no-progress"], "a_file"),
    # serve, demo (they fail before serving anything)
    (["serve", "{bad}/empty_folder", "--port", "0"], "empty_folder"),
    (["demo", "--workspace", "{bad}/a_file", "--port", "0"], "a_file"),
    # stream, listen
    (["stream", "{run}", "--init", "1,2,3", "--publish", "tcp://127.0.0.1:1", "--tracker", "ncc"], "--init"),
    (["stream", "{run}", "--init", "500,500,520,520", "--publish", "tcp://127.0.0.1:1", "--tracker", "ncc",
      "--control", "none"], "--init"),
    (["stream", "{run}", "--init", BOX, "--publish", "tcp://127.0.0.1:1", "--tracker", "nope"], "--tracker"),
    (["stream", "{run}", "--init", BOX, "--publish", "not-an-address", "--tracker", "ncc"], "--publish"),
    (["stream", "camera:99", "--init", BOX, "--publish", "tcp://127.0.0.1:1", "--tracker", "ncc"], "camera:99"),
    (["listen", "not-an-address", "--count", "1", "--timeout", "1"], "not-an-address"),
]


def _case_id(case) -> str:
    args, _ = case
    shown = [Path(a).name.strip("{}") if "{" in a else a for a in args[:6]]
    return "-".join(shown)


@pytest.mark.parametrize("case", BAD_INPUT, ids=[_case_id(c) for c in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(files, case):
    args, where = case
    files["out"].mkdir(exist_ok=True)
    before = sorted(p.name for p in files["out"].iterdir())
    done = tiptrack(*expand(args, files), expect=None, timeout=120)
    assert_one_error_line(done, where=where)
    after = sorted(p.name for p in files["out"].iterdir())
    assert after == before, f"a failed command left files behind: {sorted(set(after) - set(before))}"


@pytest.mark.parametrize("command", ["track", "stream"])  # propose and bench build theirs as track does
def test_cuda_without_cuda_is_one_line(files, command):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    args = {
        "track": ["track", files["run"], "--init", BOX, "--json", files["out"] / "track.json"],
        "stream": ["stream", files["run"], "--init", BOX, "--publish", "tcp://127.0.0.1:1"],
    }[command]
    assert_one_error_line(tiptrack(*args, "--device", "cuda", expect=None), where="--device")


def test_failed_import_leaves_no_workspace(files):
    target = files["root"] / "ws_never"
    assert_one_error_line(tiptrack("import", target, "--sequence", files["bad"] / "garbage.dcm", "--a", files["a"],
                                   "--b", files["b"], expect=None), where="garbage.dcm")
    assert not target.exists()


def test_failed_export_leaves_nothing(files):
    out = files["root"] / "export_never"
    assert_one_error_line(tiptrack("export", files["workspace"], "--format", "coco", "--out", out, "--split", "1,1,x",
                                   expect=None), where="--split")
    assert not out.exists()
    assert not [p for p in out.parent.iterdir() if p.name.startswith((".export_never", "export_never"))]


# --- JSON written atomically, in UTF-8 ------------------------------------------------
def _json_commands(files, out: Path) -> dict[str, list[str]]:
    return {
        "info": ["info", str(files["run"]), "--json", str(out)],
        "reconcile": ["reconcile", str(files["run"]), "--a", str(files["a"]), "--b", str(files["b"]), "--json", str(out)],
        "track": ["track", str(files["run"]), "--init", BOX, "--tracker", "ncc", "--json", str(out)],
    }


FAILING_VARIANT = {
    "info": lambda args, files: [str(files["bad"] / "garbage.dcm") if a == str(files["run"]) else a for a in args],
    "reconcile": lambda args, files: [str(files["bad"] / "truncated.dcm") if a == str(files["run"]) else a for a in args],
    "track": lambda args, files: args + ["--start-frame", "99"],  # fails after the sequence was opened
}


@pytest.mark.parametrize("command", sorted(FAILING_VARIANT))
def test_json_out_is_replaced_by_rename_and_kept_on_failure(files, command):
    folder = files["root"] / f"atomic_{command}"
    folder.mkdir()
    out = folder / "Ergebnis_ü.json"  # a non-ASCII name on the way
    args = _json_commands(files, out)[command]

    assert_one_error_line(tiptrack(*FAILING_VARIANT[command](args, files), expect=None))
    assert list(folder.iterdir()) == [], "a failed command must leave no OUT file (nor a temporary one)"

    out.write_text("old content\n", encoding="utf-8")
    assert_one_error_line(tiptrack(*FAILING_VARIANT[command](args, files), expect=None))
    assert out.read_text(encoding="utf-8") == "old content\n", "a failed command must not touch an existing OUT"
    assert sorted(folder.iterdir()) == [out]

    inode = out.stat().st_ino
    tiptrack(*args)
    assert out.stat().st_ino != inode, "OUT must appear by rename (a new file), not be rewritten in place"
    assert sorted(folder.iterdir()) == [out], "no temporary file left beside OUT"
    read_json(out)  # strict UTF-8, no BOM, valid JSON


def test_json_with_non_ascii_text_is_utf8(files):
    """A problem naming a file in a non-ASCII folder: the JSON holds the name, encoded as UTF-8."""
    folder = files["root"] / "Ärzte_ß"
    a_dir = folder / "Leserin_Ü"
    shutil.copytree(files["a"], a_dir)
    broken = sorted(a_dir.glob("*.json"))[0]
    broken.write_text("{ kaputt", encoding="utf-8")
    out = folder / "réconcile.json"
    done = tiptrack("reconcile", files["run"], "--a", a_dir, "--b", files["b"], "--json", out)
    assert "Traceback" not in done.stderr
    data = out.read_bytes()
    result = json.loads(data.decode("utf-8"))
    (problem,) = result["problems"]
    assert "Leserin_Ü" in problem["file"] and problem["file"].endswith(broken.name)
    if b"\\u" not in data:
        assert "Leserin_Ü".encode() in data
    # The partial problem is also one warning line on stderr naming the file.
    assert any(broken.name in line for line in done.stderr.splitlines())
