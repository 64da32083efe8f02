"""``tiptrack propose`` in a real workspace: stored proposals, confidences, model version, flags."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from annotations.boxes import Box
from annotations.reconciled import TRUSTED_STATES
from annotations.store import Workspace
from app.cli import main
from labelled_case import SIZE, save_labelme

FRAMES = 24
CONFIRMED = (0, 8, 16, 23)
WRONG = 8  # both readers agree on a box 15 px off the tip: confirmed, but wrong


def tip_center(frame: int) -> tuple[float, float]:
    return (60.0 + 1.5 * frame, 60.0 + 1.0 * frame)


def write_case(folder):
    """PNG frames of a moving blob; two readers label only CONFIRMED frames, the same way."""
    frames = folder / "frames"
    frames.mkdir(parents=True)
    rng = np.random.default_rng(3)
    rows, cols = np.mgrid[0:SIZE, 0:SIZE] + 0.5
    for index in range(FRAMES):
        cx, cy = tip_center(index)
        image = 50 + rng.normal(0, 6, (SIZE, SIZE)) + 150 * np.exp(-((cols - cx) ** 2 + (rows - cy) ** 2) / 18.0)
        Image.fromarray(np.clip(image, 0, 255).astype(np.uint8)).save(frames / f"frame_{index:04d}.png")
    for index in CONFIRMED:
        box = Box.from_center(*tip_center(index), 12.0)
        if index == WRONG:
            box = box.translated(15.0, 0.0)
        save_labelme(folder / "a", index, box)
        save_labelme(folder / "b", index, box.translated(0.3, -0.2))
    return frames


@pytest.fixture
def workspace(tmp_path):
    case = tmp_path / "case"
    frames = write_case(case)
    ws = tmp_path / "ws"
    assert main(["import", str(ws), "--sequence", str(frames), "--a", str(case / "a"), "--b", str(case / "b"),
                 "--case", "run1"]) == 0
    with Workspace.open(ws) as opened:
        states = opened.frame_states("run1")
    assert [s.frame for s in states if s.status in TRUSTED_STATES] == list(CONFIRMED)
    return ws


def test_propose_stores_proposals_and_flags_a_wrong_label(workspace, capsys):
    capsys.readouterr()
    assert main(["propose", str(workspace), "--tracker", "ncc"]) == 0
    out = capsys.readouterr().out
    assert "run1:" in out and "tracker_deviation 1" in out
    with Workspace.open(workspace) as ws:
        states = {s.frame: s for s in ws.frame_states("run1")}
    untrusted = [f for f in range(FRAMES) if f not in CONFIRMED]
    for frame in untrusted:
        proposal = states[frame].proposal
        assert proposal is not None, frame
        assert proposal.model_version == "ncc"
        assert 0.0 <= proposal.confidence <= 1.0
        assert states[frame].status not in TRUSTED_STATES  # a proposal is never a label
    # Frames next to correct labels are proposed on the tip.
    for frame in (1, 2, 17, 22):
        assert states[frame].proposal.box.center_distance(Box.from_center(*tip_center(frame), 12.0)) < 1.5
        assert states[frame].proposal.confidence > 0.5
    # The wrong confirmed label: the tracker passes it on the tip, 15 px away.
    assert "tracker_deviation" in states[WRONG].flags
    assert states[WRONG].proposal.box.center_distance(Box.from_center(*tip_center(WRONG), 12.0)) < 1.5
    assert not any("tracker_deviation" in states[f].flags for f in CONFIRMED if f != WRONG)
    # Between the wrong label and its neighbours, the runs disagree.
    assert any("forward_backward_disagreement" in states[f].flags for f in range(1, 16))


def test_correcting_the_label_clears_the_deviation_on_the_next_run(workspace, capsys):
    assert main(["propose", str(workspace), "--case", "run1", "--tracker", "ncc"]) == 0
    with Workspace.open(workspace) as ws:
        ws.decide("run1", WRONG, "reviewer1", "draw", box=Box.from_center(*tip_center(WRONG), 12.0),
                  reason="readers marked the wire body")
    capsys.readouterr()
    assert main(["propose", str(workspace), "--case", "run1", "--tracker", "ncc"]) == 0
    assert "tracker_deviation 0" in capsys.readouterr().out
    with Workspace.open(workspace) as ws:
        states = {s.frame: s for s in ws.frame_states("run1")}
    assert "tracker_deviation" not in states[WRONG].flags
    assert not any("forward_backward_disagreement" in s.flags for s in states.values())


def test_low_confidence_flag_follows_the_threshold(workspace):
    assert main(["propose", str(workspace), "--tracker", "ncc", "--low-confidence", "0.9999"]) == 0
    with Workspace.open(workspace) as ws:
        states = ws.frame_states("run1")
    flagged = [s.frame for s in states if "low_confidence" in s.flags]
    assert flagged and set(flagged) <= {f for f in range(FRAMES) if f not in CONFIRMED}


@pytest.mark.parametrize("options, message", [
    (["--case", "nope", "--tracker", "ncc"], "nope"),
    (["--tracker", "nope"], "unknown tracker"),
    (["--tracker", "ncc", "--weights", "missing.pt"], "no such weights file"),
])
def test_propose_bad_input_exits_2(workspace, capsys, options, message):
    assert main(["propose", str(workspace), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_propose_needs_a_workspace(tmp_path, capsys):
    assert main(["propose", str(tmp_path / "none"), "--tracker", "ncc"]) == 2
    assert "not a tiptrack workspace" in capsys.readouterr().err


def test_a_case_that_changes_while_the_tracker_runs_is_tracked_again_from_its_new_labels(workspace, tmp_path):
    """The probe: ``propose`` while the case is re-imported stored proposals built from the old
    trusted boxes. Here the re-import happens during the first tracker run (a real import of
    corrected files from another process's point of view: another Workspace on the same file)."""
    from annotations.sequence import open_sequence
    from app.proposals import propose_case
    from tracker import build_tracker

    case = tmp_path / "case"
    corrected = Box.from_center(*tip_center(WRONG), 12.0)
    with Workspace.open(workspace) as ws:
        info = ws.case("run1")
        with open_sequence(info.sequence_path) as sequence:
            frames = [sequence.frame(i) for i in range(len(sequence))]
        runs = []

        def reimport_during_the_first_run(_provisional):
            runs.append(ws.case_revision("run1"))
            if len(runs) == 1:
                save_labelme(case / "a", WRONG, corrected)
                save_labelme(case / "b", WRONG, corrected.translated(0.3, 0))
                assert main(["import", str(workspace), "--sequence", str(case / "frames"), "--a", str(case / "a"),
                             "--b", str(case / "b"), "--case", "run1"]) == 0

        tracker = build_tracker("ncc")
        outcome = propose_case(ws, "run1", frames, lambda: tracker, "ncc", on_run=reimport_during_the_first_run)
        assert runs[-1] > runs[0], "the case was tracked again after the re-import"
        state = ws.frame_state("run1", WRONG)
        assert state.box.center_distance(corrected) < 0.5
        assert "tracker_deviation" not in state.flags  # the proposals come from the corrected label
        assert [e.action for e in ws.audit_log("run1")].count("store_proposals") == 1
        assert outcome.changed > 0


def test_a_case_that_keeps_changing_gets_no_proposals(workspace):
    from annotations.errors import ConflictError
    from annotations.sequence import open_sequence
    from app.proposals import PROPOSE_ATTEMPTS, propose_case
    from tracker import build_tracker

    with Workspace.open(workspace) as ws:
        with open_sequence(ws.case("run1").sequence_path) as sequence:
            frames = [sequence.frame(i) for i in range(len(sequence))]
        def a_reviewer_keeps_deciding(_provisional):  # decides frame 1, undoes it, decides it again...
            if ws.frame_state("run1", 1).decided_by is None:
                ws.decide("run1", 1, "reviewer1", "not_visible")
            else:
                ws.undo("run1", "reviewer1")

        tracker = build_tracker("ncc")
        with pytest.raises(ConflictError, match=f"changed under the tracker {PROPOSE_ATTEMPTS} times"):
            propose_case(ws, "run1", frames, lambda: tracker, "ncc", on_run=a_reviewer_keeps_deciding)
        assert all(s.proposal is None for s in ws.frame_states("run1"))
        assert "store_proposals" not in [e.action for e in ws.audit_log("run1")]
