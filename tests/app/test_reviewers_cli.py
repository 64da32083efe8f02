"""``tiptrack reviewers``: the roster from the command line."""

from __future__ import annotations

import json
import re

from annotations.store import Workspace
from app.cli import main


def test_add_prints_the_key_once_and_list_shows_names_and_roles(tmp_path, capsys):
    workspace = tmp_path / "ws"
    assert main(["reviewers", "add", str(workspace), "Dr Lee", "--adjudicator", "--annotator-a", "case7"]) == 0
    captured = capsys.readouterr()
    key = re.search(r"sign-in key of Dr Lee \(shown once; give it to Dr Lee only\): (\S+)", captured.out).group(1)
    assert f"sign-in link: http://127.0.0.1:8080/?key={key}" in captured.out
    assert "no case named 'case7' yet" in captured.err
    assert main(["reviewers", "add", str(workspace), "dr_r", "--reviewer", "--url", "http://review.example.org:9000"]) == 0
    assert "http://review.example.org:9000/?key=" in capsys.readouterr().out

    assert main(["reviewers", "list", str(workspace)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == ["Dr Lee: adjudicator, annotator_a of case7", "dr_r: reviewer"]
    assert key not in out
    assert main(["reviewers", "list", str(workspace), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed[0] == {"name": "Dr Lee", "roles": [{"role": "adjudicator", "case": None},
                                                      {"role": "annotator_a", "case": "case7"}]}
    with Workspace.open(workspace) as opened:
        assert opened.reviewer_by_secret(key).name == "Dr Lee"


def test_look_alikes_and_missing_roles_are_one_line_errors(tmp_path, capsys):
    workspace = tmp_path / "ws"
    assert main(["reviewers", "add", str(workspace), "dr_a", "--reviewer"]) == 0
    capsys.readouterr()
    for argv, expected in (
        (["reviewers", "add", str(workspace), "DR_A", "--reviewer"], "already has this reviewer"),
        (["reviewers", "add", str(workspace), "dr\u200b_a", "--reviewer"], "invisible or control character"),
        (["reviewers", "add", str(workspace), "dr_\u0430", "--reviewer"], "mixes scripts"),
        (["reviewers", "add", str(workspace), "dr_x"], "at least one role"),
        (["reviewers", "add", str(workspace), "dr_x", "--annotator-a", "c", "--annotator-b", "c"], "annotator A and B of c"),
        (["reviewers", "remove", str(workspace), "nobody"], "no reviewer named 'nobody'"),
        (["reviewers", "list", str(tmp_path / "none")], "not a tiptrack workspace"),
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("tiptrack: error: ") and err.count("\n") == 1 and expected in err, err


def test_new_secret_and_remove(tmp_path, capsys):
    workspace = tmp_path / "ws"
    assert main(["reviewers", "add", str(workspace), "dr_a", "--reviewer"]) == 0
    old = re.search(r"\): (\S+)", capsys.readouterr().out).group(1)
    assert main(["reviewers", "new-secret", str(workspace), "DR_A"]) == 0
    new = re.search(r"\): (\S+)", capsys.readouterr().out).group(1)
    with Workspace.open(workspace) as opened:
        assert opened.reviewer_by_secret(old) is None and opened.reviewer_by_secret(new).name == "dr_a"
    assert main(["reviewers", "remove", str(workspace), "dr_a"]) == 0
    assert "their decisions stay" in capsys.readouterr().out
    with Workspace.open(workspace) as opened:
        assert opened.reviewers() == []
        assert [e.action for e in opened.audit_log()] == ["reviewer_added", "reviewer_new_secret", "reviewer_removed"]


def test_an_import_names_its_readers_after_the_roster(tmp_path, capsys):
    from labelled_case import write_case

    workspace = tmp_path / "ws"
    assert main(["reviewers", "add", str(workspace), "Dr Smith", "--annotator-a", "run1"]) == 0
    assert main(["reviewers", "add", str(workspace), "Dr Brown", "--annotator-b", "run1", "--reviewer"]) == 0
    case = write_case(tmp_path / "case")
    assert main(["import", str(workspace), "--sequence", str(case["sequence"]), "--a", str(case["a"]),
                 "--b", str(case["b"]), "--case", "run1"]) == 0
    with Workspace.open(workspace) as opened:
        info = opened.case("run1")
        assert (info.annotator_a, info.annotator_b) == ("Dr Smith", "Dr Brown")
        assert opened.roles_on("dr brown", "run1") == {"annotator_b", "reviewer"}
