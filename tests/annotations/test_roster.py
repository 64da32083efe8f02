"""Reviewer identity and roles in the store: the roster, names that look alike, and the
protocol's refusal of anyone deciding their own reading, on a real SQLite file."""

from __future__ import annotations

import pytest

from annotations.boxes import Box
from annotations.errors import BadInputError, ConflictError
from annotations.names import checked_name, name_key, same_person
from annotations.roster import Role, hash_secret
from annotations.store import Workspace
from tests.annotations.test_store import BOX, FACTS, annotations_for_case, import_case

ZERO_WIDTH_SPACE = "\u200b"
CYRILLIC_A = "\u0430"  # looks like the Latin a


@pytest.fixture
def workspace(tmp_path):
    """case1 of test_store (0 confirmed, 1 disagreement, 2 single A, 3 single B, 4 absent, 5 nothing),
    read by dr_a and dr_b, with no roster yet."""
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        import_case(ws, *annotations_for_case())
        yield ws


def roster_of_four(ws):
    secrets = {}
    for name, roles in (
        ("dr_a", [Role("annotator_a", "case1"), Role("adjudicator")]),
        ("dr_b", [Role("annotator_b", "case1"), Role("reviewer")]),
        ("dr_c", [Role("adjudicator")]),
        ("dr_r", [Role("reviewer")]),
    ):
        _, secrets[name] = ws.add_reviewer(name, roles, added_by="admin")
    return secrets


# --- names --------------------------------------------------------------------------------
def test_look_alike_names_are_one_person():
    assert same_person("dr_a", f"dr{ZERO_WIDTH_SPACE}_a")
    assert same_person("dr_a", f"dr_{CYRILLIC_A}")
    assert same_person("Dr Lee", " dr  lee ")
    assert same_person("ｄｒ_ａ", "dr_a")  # full-width letters (NFKC)
    assert not same_person("dr_a", "dr_b")
    assert not same_person("", "")
    assert name_key("Алиса") != name_key("Alice")  # a Cyrillic name is a name, not a look-alike


def test_a_roster_name_may_not_hide_characters_or_mix_scripts():
    assert checked_name("  Dr.  O'Brien-Smith ") == "Dr. O'Brien-Smith"
    assert checked_name("Алиса") == "Алиса"
    with pytest.raises(BadInputError, match="invisible or control character U\\+200B"):
        checked_name(f"dr{ZERO_WIDTH_SPACE}_a")
    with pytest.raises(BadInputError, match="mixes scripts"):
        checked_name(f"dr_{CYRILLIC_A}")
    with pytest.raises(BadInputError, match="at most 64 characters"):
        checked_name("x" * 65)
    with pytest.raises(BadInputError, match="control character"):
        checked_name("dr\na")


# --- the roster ---------------------------------------------------------------------------
def test_the_roster_keeps_names_and_roles_and_only_a_hash_of_each_secret(workspace):
    reviewer, secret = workspace.add_reviewer("Dr Lee", [Role("reviewer"), Role("annotator_a", "case9")], added_by="admin")
    assert len(secret) >= 32
    assert reviewer.roles_on("case9") == {"reviewer", "annotator_a"}
    assert reviewer.roles_on("case1") == {"reviewer"}
    assert workspace.roles_on(" dr lee", "case9") == {"reviewer", "annotator_a"}
    assert workspace.roles_on("nobody", "case9") == frozenset()
    assert workspace.reviewer_by_secret(secret).name == "Dr Lee"
    assert workspace.reviewer_by_secret(secret[:-1] + ("A" if secret[-1] != "A" else "B")) is None
    assert workspace.reviewer_by_secret("short") is None
    raw = workspace.path.read_bytes() + (workspace.folder / "tiptrack.sqlite-wal").read_bytes()
    assert secret.encode() not in raw and hash_secret(secret).encode() in raw
    added = [entry for entry in workspace.audit_log() if entry.action == "reviewer_added"]
    assert added[-1].after == {"name": "Dr Lee", "roles": ["annotator_a of case9", "reviewer"]}
    assert secret not in str(workspace.audit_log())


def test_look_alikes_of_a_reviewer_cannot_be_added_as_another_person(workspace):
    workspace.add_reviewer("dr_a", [Role("reviewer")])
    for look_alike in ("DR_A", " dr_a ", "ｄｒ_ａ"):
        with pytest.raises(BadInputError, match="already has this reviewer"):
            workspace.add_reviewer(look_alike, [Role("reviewer")])
    with pytest.raises(BadInputError, match="invisible"):
        workspace.add_reviewer(f"dr{ZERO_WIDTH_SPACE}_a", [Role("reviewer")])
    with pytest.raises(BadInputError, match="mixes scripts"):
        workspace.add_reviewer(f"dr_{CYRILLIC_A}", [Role("reviewer")])
    assert [r.name for r in workspace.reviewers()] == ["dr_a"]


def test_roles_are_checked_when_added(workspace):
    with pytest.raises(BadInputError, match="at least one role"):
        workspace.add_reviewer("dr_x", [])
    with pytest.raises(BadInputError, match="annotator A and B of case1"):
        workspace.add_reviewer("dr_x", [Role("annotator_a", "case1"), Role("annotator_b", "case1")])
    workspace.add_reviewer("dr_x", [Role("annotator_a", "case1")])
    with pytest.raises(BadInputError, match="dr_x is already annotator_a of case1"):
        workspace.add_reviewer("dr_y", [Role("annotator_a", "case1")])


def test_remove_and_new_secret(workspace):
    _, old = workspace.add_reviewer("dr_x", [Role("reviewer")])
    _, new = workspace.replace_secret("DR_X")
    assert workspace.reviewer_by_secret(old) is None and workspace.reviewer_by_secret(new).name == "dr_x"
    workspace.remove_reviewer("dr_x")
    assert workspace.reviewers() == [] and workspace.reviewer_by_secret(new) is None
    with pytest.raises(BadInputError, match="no reviewer named"):
        workspace.remove_reviewer("dr_x")


# --- decisions under a roster -----------------------------------------------------------------
def test_with_a_roster_only_its_members_decide_under_its_spelling_of_their_name(workspace):
    roster_of_four(workspace)
    with pytest.raises(BadInputError, match="not in this workspace's roster"):
        workspace.decide("case1", 2, "mallory", "confirm")
    state = workspace.decide("case1", 2, " DR_R ", "confirm")
    assert state.decided_by == "dr_r" and state.status == "second_reader"
    assert workspace.undo("case1", "Dr_R").frame == 2


def test_a_reviewer_is_a_second_reader_and_an_adjudicator_settles_disputes(workspace):
    roster_of_four(workspace)
    with pytest.raises(BadInputError, match="dr_r is not an adjudicator: only an adjudicator decides a frame whose readers disagree"):
        workspace.decide("case1", 1, "dr_r", "accept_consensus")
    with pytest.raises(BadInputError, match="readers agreed"):
        workspace.decide("case1", 0, "dr_r", "not_visible")
    # The adjudicator settles it with a reader's box (the consensus of readers apart is refused to anyone).
    assert workspace.decide("case1", 1, "dr_c", "accept_a").decided_by == "dr_c"
    assert workspace.decide("case1", 5, "dr_r", "draw", box=Box(10, 10, 22, 22)).decided_by == "dr_r"


@pytest.mark.parametrize("with_roster", [False, True])
def test_nobody_decides_their_own_reading(workspace, with_roster):
    """A (dr_a) and B (dr_b) are refused every decision on a frame they read, but taking the
    other reader's box; with a roster as without one (where the case's names say who read)."""
    if with_roster:
        roster_of_four(workspace)
    counts = workspace.row_counts()
    refusals = [
        (1, "dr_a", "accept_consensus", {}, "made reading A of this frame and cannot accept the consensus of their own"),
        (1, "dr_b", "accept_consensus", {}, "made reading B"),
        (1, "dr_a", "accept_a", {}, "dr_a drew this box and cannot adjudicate"),
        (1, "dr_a", "draw", {"box": BOX}, "cannot draw the label of their own reading"),
        (1, "dr_b", "not_visible", {}, "cannot mark the tip not visible on their own reading"),
        (3, "dr_b", "not_visible", {}, "made reading B"),  # B's own single reading
        (3, "dr_b", "draw", {"box": BOX.translated(25, 0)}, "made reading B"),  # B's own box, drawn again
        (3, "dr_b", "confirm", {}, "cannot confirm"),
        (2, "dr_a", "confirm", {}, "cannot confirm"),
        (0, "dr_a", "not_visible", {}, "made reading A"),
        (4, "dr_b", "draw", {"box": BOX}, "made reading B"),
    ]
    for frame, who, action, extra, message in refusals:
        with pytest.raises(BadInputError, match=message):
            workspace.decide("case1", frame, who, action, **extra)
    # Look-alikes of the annotator's name are the annotator.
    with pytest.raises(BadInputError, match="cannot confirm"):
        workspace.decide("case1", 3, f"dr{ZERO_WIDTH_SPACE}_b", "confirm")
    with pytest.raises(BadInputError, match="cannot accept the consensus"):
        workspace.decide("case1", 1, f"dr_{CYRILLIC_A}", "accept_consensus")
    assert workspace.row_counts() == counts
    # Agreeing with the other reader is two people; so is confirming a frame one did not read.
    assert workspace.decide("case1", 1, "dr_a", "accept_b").source == "annotator_b"
    assert workspace.decide("case1", 2, "dr_b", "confirm").status == "second_reader"


def test_roles_say_who_read_a_case_even_under_another_name(tmp_path):
    """The roster's annotator A of a case is its reader, whatever name the import gave."""
    with Workspace.open(tmp_path / "ws", create=True) as ws:
        ws.import_readings("case1", FACTS, *annotations_for_case(), a_dir="/data/annotator_a",
                           b_dir="/data/annotator_b", annotator_a="folder a", annotator_b="folder b")
        ws.add_reviewer("Dr Smith", [Role("annotator_a", "case1"), Role("adjudicator")])
        assert ws.roles_on("dr smith", "case1") == {"annotator_a", "adjudicator"}
        with pytest.raises(BadInputError, match="Dr Smith made reading A"):
            ws.decide("case1", 1, "Dr Smith", "accept_consensus")


# --- readings from the browser ------------------------------------------------------------
def test_an_annotator_saves_their_own_side_only_and_an_import_keeps_it(workspace):
    roster_of_four(workspace)
    with pytest.raises(BadInputError, match="dr_b is not annotator A of case 'case1'"):
        workspace.save_reading("case1", 5, "dr_b", "annotator_a", [BOX])
    with pytest.raises(BadInputError, match="dr_c is not annotator B"):
        workspace.save_reading("case1", 5, "dr_c", "annotator_b", [BOX])
    seen = workspace.frame_state("case1", 5)
    state = workspace.save_reading("case1", 5, "DR_A", "annotator_a", [BOX], expected_revision=seen.revision)
    assert state.status == "single_a" and state.a == BOX
    with pytest.raises(ConflictError):
        workspace.save_reading("case1", 5, "dr_a", "annotator_a", [BOX.translated(1, 0)], expected_revision=seen.revision)
    entry = workspace.audit_log("case1")[-1]
    assert (entry.who, entry.action, entry.frame) == ("dr_a", "save_reading", 5)
    # The reader of a browser reading may not confirm it, whatever the case's annotator names say.
    with pytest.raises(BadInputError, match="cannot confirm"):
        workspace.decide("case1", 5, "dr_a", "confirm")
    assert workspace.decide("case1", 5, "dr_r", "confirm").status == "second_reader"
    # Re-importing the folders (which hold no file for frame 5) keeps the browser reading.
    result = import_case(workspace, *annotations_for_case())
    assert not result.changed
    assert workspace.frame_state("case1", 5).a == BOX
    # "No tip here" is a reading too: B's empty reading against A's box is a disagreement about presence.
    state = workspace.save_reading("case1", 5, "dr_b", "annotator_b", [])
    assert state.b is None and state.protocol_status == "single_a" and "disagreement" in state.flags


def test_a_case_revision_counts_label_changes_but_not_proposals(workspace):
    roster_of_four(workspace)
    start = workspace.case_revision("case1")
    workspace.store_proposals("case1", "ncc-test", [(5, BOX, 0.9, ())])
    assert workspace.case_revision("case1") == start
    workspace.decide("case1", 2, "dr_r", "confirm")
    assert workspace.case_revision("case1") == start + 1
    revision, states = workspace.frame_states_at("case1")
    assert revision == start + 1 and len(states) == 6
    with pytest.raises(ConflictError, match="changed while the tracker ran"):
        workspace.store_proposals("case1", "ncc-test", [(5, BOX.translated(1, 0), 0.9, ())], expected_case_revision=start)
    assert workspace.frame_state("case1", 5).proposal.box == BOX
    assert workspace.store_proposals("case1", "ncc-test", [(5, BOX.translated(1, 0), 0.9, ())],
                                     expected_case_revision=revision) == 1


def test_a_reason_has_a_length_limit(workspace):
    counts = workspace.row_counts()
    with pytest.raises(BadInputError, match="a reason has at most 2000 characters"):
        workspace.decide("case1", 2, "dr_c", "confirm", reason="x" * 2001)
    assert workspace.row_counts() == counts
    assert workspace.decide("case1", 2, "dr_c", "confirm", reason="x" * 2000).reason == "x" * 2000
