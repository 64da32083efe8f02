"""The benchmark of what ``tiptrack propose`` gives a reviewer: its trusted labels, its figures, its command."""

from __future__ import annotations

import json

import pytest

from annotations.synthetic import generate_case
from benchmarks.propose_bench import Proposed, figures, main, trusted_labels


@pytest.fixture(scope="module")
def case():
    return generate_case(171905, frames=40)


def test_trusted_labels_are_every_kth_frame_from_the_first_visible_tip_and_hidden_ones_say_so(case):
    first = case.visible.index(True)
    anchors, moved = trusted_labels(case, 5, 0.0, seed=1)
    assert sorted(anchors) == list(range(first, 40, 5)) and not moved
    for frame, box in anchors.items():
        assert (box is None) == (not case.visible[frame])
        assert box is None or box == case.boxes[frame]


def test_moved_labels_lie_8_to_20_px_off_and_the_same_seed_moves_the_same_ones(case):
    anchors, moved = trusted_labels(case, 3, 0.5, seed=7)
    assert moved and moved == trusted_labels(case, 3, 0.5, seed=7)[1]
    assert moved != trusted_labels(case, 3, 0.5, seed=8)[1]
    for frame, box in anchors.items():
        if box is not None:
            distance = box.center_distance(case.boxes[frame])
            assert 8.0 <= distance <= 20.0 if frame in moved else distance == 0.0


def test_figures_count_bad_flagged_and_what_slips_through():
    run = {"proposals": [Proposed(True, 0.5, 0.95, ()),
                         Proposed(True, 9.0, 0.97, ()),  # bad, confident, both runs agree: slips through
                         Proposed(True, 12.0, 0.99, ("forward_backward_disagreement",)),  # bad, caught
                         Proposed(True, 1.0, 0.60, ("low_confidence",)),  # right, flagged
                         Proposed(False, None, 0.30, ("low_confidence",))],  # hidden tip, flagged
           "moved": 2, "moved_flagged": 1, "right": 5, "right_flagged": 0}
    f = figures([run], low_confidence=0.8)
    assert f["proposals"] == 4 and f["bad"] == 0.5 and f["flagged"] == 0.5
    assert f["bad_flagged"] == 0.5 and f["slips_through"] == 0.25
    assert f["mean_error_unflagged_px"] == pytest.approx(4.75)
    assert f["hidden_proposals"] == 1 and f["hidden_flagged"] == 1.0
    assert f["moved_flagged"] == 0.5 and f["right_labels_flagged"] == 0.0
    stricter = figures([run], low_confidence=0.98)  # the confident bad one is caught at a higher bar
    assert stricter["bad_flagged"] == 1.0 and stricter["slips_through"] == 0.0
    alone = figures([run], low_confidence=0.8, forward_backward=False)
    assert alone["bad_flagged"] == 0.0 and alone["slips_through"] == 0.5


def test_the_command_proposes_every_untrusted_frame_and_flags_moved_labels(tmp_path, capsys):
    out = tmp_path / "propose.json"
    assert main(["--seeds", "171905", "--frames", "40", "--every", "8", "--wrong-labels", "0.5",
                 "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert table.startswith("| trusted every | proposals |") and "| 8 | 0.8 |" in table
    report = json.loads(out.read_text())
    entry = report["spacings"]["8"]["default"]
    assert report["seeds"] == [171905] and report["wrong_labels"] == 0.5
    assert entry["proposals"] > 20 and entry["moved_labels"] >= 1
    assert 0.0 <= entry["flagged"] <= 1.0 and entry["moved_flagged"] is not None
    assert set(report["spacings"]["8"]["bars"]) == {"0.5", "0.8", "0.9", "0.95"}


@pytest.mark.parametrize("options", [["--every", "1"], ["--wrong-labels", "1.5"]])
def test_bad_options_exit_2(options):
    with pytest.raises(SystemExit) as exit_info:
        main(["--seeds", "171905", *options])
    assert exit_info.value.code == 2
