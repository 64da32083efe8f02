"""The protocol against injected annotator errors on synthetic cases (the issue's figures, small)."""

from __future__ import annotations

import json

import pytest

from annotations.evaluate_protocol import evaluate_case, total
from annotations.protocol import Thresholds
from annotations.synthetic import generate_case
from annotations.synthetic.annotators import simulate_annotators
from annotations.synthetic.writer import write_case
from app.cli import main


@pytest.fixture(scope="module")
def cases():
    made = []
    for seed in (1, 5):  # boxes of 10.5 and 12.1 px
        # Runs where the readers can see the target: the jitter figure is theirs on a visible target
        # (where it is hidden their spread doubles, and the protocol rightly flags more of it).
        case = generate_case(seed, frames=40, families={"contrast": "none", "dose": "high"})
        # More gross errors than usual so that a short run has several of them.
        simulated, events = simulate_annotators(case, seed, gross_rate=0.08)
        made.append((case, simulated, events))
    return made


def test_gross_errors_are_flagged_and_jitter_mostly_is_not(cases):
    results = [evaluate_case(case, simulated, events, Thresholds()) for case, simulated, events in cases]
    summary = total(results)
    assert summary.gross_frames >= 4
    assert summary.gross_recall >= 0.98
    # A frame that both readers skipped is "confirmed absent" (or unlabeled): nothing to flag it by.
    missed_by_both = sum(
        len({e.frame for e in events if e.kind == "missed" and e.annotator == "a"}
            & {e.frame for e in events if e.kind == "missed" and e.annotator == "b"})
        for _, _, events in cases
    )
    assert summary.missed_flagged >= summary.missed_frames - missed_by_both
    assert summary.clean_flag_rate <= 0.05
    assert summary.consensus_error_px < summary.a_error_px
    assert summary.consensus_error_px < summary.b_error_px


def test_an_iou_only_rule_would_flag_far_more_jitter(cases):
    # Why the centre distance does the work: IoU >= 0.5 alone is too strict for ~12 px boxes.
    strict = Thresholds(max_center_mm=100, max_center_px=100, min_iou=0.5, max_size_ratio=100)
    default = total([evaluate_case(c, s, e, Thresholds()) for c, s, e in cases])
    iou_only = total([evaluate_case(c, s, e, strict) for c, s, e in cases])
    assert iou_only.clean_flag_rate > 2 * default.clean_flag_rate


def test_reconcile_on_the_written_case_flags_every_injected_gross_error(tmp_path):
    case = generate_case(9, frames=24)
    folder = write_case(case, tmp_path / "case_009")
    truth = json.loads((folder / "ground_truth.json").read_text())
    out = tmp_path / "reconcile.json"
    assert main(["reconcile", str(folder / "run.dcm"), "--a", str(folder / "annotator_a"), "--b",
                 str(folder / "annotator_b"), "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["pixel_spacing_mm"] == pytest.approx(case.pixel_spacing_mm, rel=1e-3)
    decisions = result["decisions"]
    for event in truth["annotator_events"]:
        assert decisions[event["frame"]]["flags"], event
    clean = set(range(24)) - {event["frame"] for event in truth["annotator_events"]}
    # The 5 % figure needs more frames than this short run (see the test above); here most
    # frames without an injected event must simply come out confirmed without flags.
    assert sum(1 for f in clean if decisions[f]["status"] == "confirmed" and not decisions[f]["flags"]) >= 0.8 * len(clean)
