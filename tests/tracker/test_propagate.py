"""Proposals between trusted frames and their flags."""

from __future__ import annotations

import numpy as np
import pytest

from tracker.baselines.ncc import NCCTracker
from tracker.propagate import BACKWARD, FORWARD, PropagationSettings, propagate
from tracking_sequences import blob_sequence


@pytest.fixture(scope="module")
def blob():
    return blob_sequence(frames=30)


def by_frame(propagation):
    return {p.frame: p for p in propagation.proposals}


def test_fills_every_untrusted_frame_close_to_the_truth(blob):
    frames, truth = blob
    anchors = {0: truth[0], 15: truth[15], 29: truth[29]}
    result = propagate(frames, anchors, NCCTracker)
    proposals = by_frame(result)
    assert sorted(proposals) == [f for f in range(30) if f not in anchors]
    assert result.runs == 4  # 0 forward, 15 both ways, 29 backward
    for frame, proposal in proposals.items():
        assert proposal.box.center_distance(truth[frame]) < 1.0
        assert proposal.flags == ()
        assert 0.5 <= proposal.confidence <= 1.0
        assert proposal.forward_backward_px is not None and proposal.forward_backward_px < 1.0
    assert proposals[5].anchor in (0, 15) and proposals[20].anchor in (15, 29)


def test_one_sided_stretches_are_tracked_from_the_nearest_trusted_frame(blob):
    frames, truth = blob
    result = propagate(frames, {10: truth[10]}, NCCTracker)
    proposals = by_frame(result)
    assert sorted(proposals) == [f for f in range(30) if f != 10]
    assert all(p.forward_backward_px is None for p in proposals.values())
    assert proposals[3].direction == BACKWARD and proposals[20].direction == FORWARD


def test_a_wrong_trusted_label_gets_tracker_deviation(blob):
    frames, truth = blob
    wrong = truth[15].translated(20.0, -8.0)
    result = propagate(frames, {0: truth[0], 15: wrong, 29: truth[29]}, NCCTracker)
    proposals = by_frame(result)
    assert result.flagged("tracker_deviation") == [15]
    assert proposals[15].box.center_distance(truth[15]) < 1.0  # the tracker's box, where the tip is
    assert proposals[15].deviation_px == pytest.approx(wrong.center_distance(proposals[15].box))
    # Runs started on the wrong label disagree with the ones started on right labels.
    assert set(result.flagged("forward_backward_disagreement")) & set(range(1, 15))
    # The best-confidence proposal still sits on the tip next to the correct labels.
    assert proposals[2].box.center_distance(truth[2]) < 1.0
    assert proposals[27].box.center_distance(truth[27]) < 1.0


def test_low_confidence_where_the_tip_vanishes():
    frames, truth = blob_sequence(frames=30, vanish_from=20)
    result = propagate(frames, {0: truth[0]}, NCCTracker)
    low = result.flagged("low_confidence")
    assert low and min(low) >= 20
    assert len(low) >= 8  # most of the frames without a tip
    assert not set(range(1, 20)) & set(low)


def test_a_trusted_absent_frame_ends_the_runs(blob):
    frames, truth = blob
    result = propagate(frames, {0: truth[0], 10: None}, NCCTracker)
    assert sorted(by_frame(result)) == list(range(1, 10))


def test_thresholds_are_settings(blob):
    frames, truth = blob
    strict = PropagationSettings(low_confidence=0.999)
    result = propagate(frames, {0: truth[0]}, NCCTracker, strict)
    assert len(result.flagged("low_confidence")) == 29


def test_no_trusted_box_gives_no_proposals(blob):
    frames, _ = blob
    assert propagate(frames, {}, NCCTracker).proposals == []
    assert propagate(frames, {4: None}, NCCTracker).proposals == []


def test_tracks_frames_given_in_reverse(blob):
    """Backward runs see the frames in reverse: the track must still follow the truth."""
    frames, truth = blob
    reversed_frames = np.ascontiguousarray(frames[::-1])
    result = propagate(reversed_frames, {0: truth[29]}, NCCTracker)
    for proposal in result.proposals:
        assert proposal.box.center_distance(truth[29 - proposal.frame]) < 1.0


def test_a_wrong_last_label_is_blamed_not_its_correct_neighbour(blob):
    frames, truth = blob
    anchors = {0: truth[0], 15: truth[15], 29: truth[29].translated(-18.0, 0.0)}
    assert propagate(frames, anchors, NCCTracker).flagged("tracker_deviation") == [29]


def test_with_two_labels_the_confident_run_decides(blob):
    """A label 16 px off the tip cuts a template of background: its run is not confident,
    so only the run from the correct label counts, and it blames the wrong one."""
    frames, truth = blob
    anchors = {0: truth[0], 12: truth[12].translated(0.0, 16.0)}
    result = propagate(frames, anchors, NCCTracker)
    assert result.flagged("tracker_deviation") == [12]
    assert all(p.confidence < 0.5 for p in result.proposals if p.anchor == 12 and p.frame > 12)


def test_provisional_proposals_arrive_after_every_run_and_end_as_the_final_ones(blob):
    frames, truth = blob
    anchors = {0: truth[0], 15: truth[15], 29: truth[29]}
    batches = []
    result = propagate(frames, anchors, NCCTracker, on_run=batches.append)
    assert len(batches) == result.runs == 4
    sizes = [len(batch) for batch in batches]
    assert sizes == sorted(sizes) and sizes[0] > 0  # they grow as runs arrive
    assert all(p.frame not in anchors for batch in batches for p in batch)
    assert {p.frame: p.box for p in batches[-1]} == {p.frame: p.box for p in result.proposals}


def test_runs_that_land_on_the_next_label_vouch_for_a_low_confidence(blob):
    """Under a bar no confidence reaches, frames between two labels that both runs reach and
    land from are verified and unflagged; frames past the last label rest on the confidence."""
    frames, truth = blob
    strict = PropagationSettings(low_confidence=0.999)
    proposals = by_frame(propagate(frames, {0: truth[0], 15: truth[15], 25: truth[25]}, NCCTracker, strict))
    between = [f for f in range(1, 25) if f != 15]
    assert all(proposals[f].verified and proposals[f].flags == () for f in between)
    assert all(not proposals[f].verified and proposals[f].flags == ("low_confidence",) for f in range(26, 30))


def test_a_run_that_ends_off_the_next_label_flags_what_it_proposed(blob):
    frames, truth = blob
    wrong = truth[15].translated(20.0, -8.0)
    result = propagate(frames, {0: truth[0], 15: wrong}, NCCTracker)
    proposals = by_frame(result)
    assert result.flagged("tracker_deviation") == [15]
    from_first = [f for f in range(1, 15) if proposals[f].anchor == 0]
    assert from_first and all("run_missed_label" in proposals[f].flags for f in from_first)
    assert not any(p.verified for p in proposals.values())
