"""The double-confirmation protocol on constructed readings: every state, flag and action."""

from __future__ import annotations

import pytest

from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.protocol import (
    FLAG_WEIGHTS,
    Proposal,
    Thresholds,
    compare_boxes,
    compare_frame,
    disagreement_reasons,
    refusal,
    review_outcome,
    severity,
    summarize,
)
from annotations.readings import Reading

SIZE = dict(height=512, width=512)


def reading(*boxes: Box, frame: int = 0, who: str = "a", flags=()) -> Reading:
    return Reading(frame=frame, file=f"annotator_{who}/frame_{frame:04d}.json", checksum=f"{who}{frame}", boxes=tuple(boxes),
                   flags=tuple(flags))


BOX = Box.from_center(100, 100, 12)


def test_agreeing_boxes_are_confirmed_with_the_mean_as_consensus():
    other = BOX.translated(1.0, -1.0)
    result = compare_frame(0, reading(BOX), reading(other, who="b"), Thresholds(), **SIZE)
    assert result.status == "confirmed"
    assert result.flags == ()
    assert result.severity == 0
    assert result.box == Box.from_center(100.5, 99.5, 12)
    assert result.center_distance_px == pytest.approx(2**0.5)
    assert result.center_distance_mm is None
    decision = result.to_dict()
    assert list(decision) == ["frame", "status", "box", "a", "b", "center_distance_px", "center_distance_mm", "iou", "flags"]


def test_a_three_pixel_diagonal_shift_of_a_small_box_is_still_confirmed():
    # IoU of this pair is 0.39: an IoU-only rule at 0.5 would call it a disagreement.
    shifted = BOX.translated(3, 3)
    assert BOX.iou(shifted) < 0.5
    result = compare_frame(0, reading(BOX), reading(shifted, who="b"), Thresholds(max_center_px=4.5), **SIZE)
    assert result.status == "confirmed"


def test_far_apart_boxes_disagree_and_rank_above_single_readers():
    far = compare_frame(0, reading(BOX), reading(BOX.translated(30, 0), who="b"), Thresholds(), **SIZE)
    near = compare_frame(0, reading(BOX), reading(BOX.translated(5, 0), who="b"), Thresholds(), **SIZE)
    single = compare_frame(0, reading(BOX), None, Thresholds(), **SIZE)
    assert far.status == near.status == "disagreement"
    assert far.flags == ("disagreement",) and far.box is None and far.consensus is not None
    assert far.severity > near.severity > single.severity > 0


def test_each_threshold_alone_can_reject_a_pair():
    bigger = Box.from_center(100, 100, 24)  # same centre, IoU 0.25, size ratio 2
    assert compare_frame(0, reading(BOX), reading(bigger, who="b"), Thresholds(), **SIZE).status == "disagreement"
    relaxed = Thresholds(min_iou=0.2, max_size_ratio=2.5)
    assert compare_frame(0, reading(BOX), reading(bigger, who="b"), relaxed, **SIZE).status == "confirmed"
    only_iou = Thresholds(min_iou=0.2, max_size_ratio=1.5)
    assert compare_frame(0, reading(BOX), reading(bigger, who="b"), only_iou, **SIZE).status == "disagreement"
    shifted = BOX.translated(3, 0)
    assert compare_frame(0, reading(BOX), reading(shifted, who="b"), Thresholds(max_center_px=2.9), **SIZE).status == "disagreement"
    assert compare_frame(0, reading(BOX), reading(shifted, who="b"), Thresholds(max_center_px=3.1), **SIZE).status == "confirmed"


def test_centre_distance_is_judged_in_mm_when_the_spacing_is_known():
    shifted = BOX.translated(3, 0)  # 3 px
    thresholds = Thresholds(max_center_mm=0.6, max_center_px=10)
    coarse = compare_frame(0, reading(BOX), reading(shifted, who="b"), thresholds, pixel_spacing_mm=0.3, **SIZE)
    fine = compare_frame(0, reading(BOX), reading(shifted, who="b"), thresholds, pixel_spacing_mm=0.1, **SIZE)
    unknown = compare_frame(0, reading(BOX), reading(shifted, who="b"), thresholds, **SIZE)
    assert coarse.status == "disagreement" and coarse.center_distance_mm == pytest.approx(0.9)
    assert fine.status == "confirmed" and fine.center_distance_mm == pytest.approx(0.3)
    assert unknown.status == "confirmed" and unknown.center_distance_mm is None


def test_single_readers_and_presence_disagreement():
    only_a = compare_frame(0, reading(BOX), None, Thresholds(), **SIZE)
    only_b = compare_frame(0, None, reading(BOX, who="b"), Thresholds(), **SIZE)
    a_drew_b_said_no = compare_frame(0, reading(BOX), reading(who="b"), Thresholds(), **SIZE)
    assert (only_a.status, only_a.flags, only_a.a, only_a.b) == ("single_a", ("single_reader",), BOX, None)
    assert (only_b.status, only_b.flags) == ("single_b", ("single_reader",))
    assert a_drew_b_said_no.status == "single_a"
    assert set(a_drew_b_said_no.flags) == {"disagreement", "single_reader"}
    assert a_drew_b_said_no.severity > only_a.severity


def test_absent_and_unlabeled():
    both_empty = compare_frame(0, reading(), reading(who="b"), Thresholds(), **SIZE)
    one_empty = compare_frame(0, reading(), None, Thresholds(), **SIZE)
    nothing = compare_frame(0, None, None, Thresholds(), **SIZE)
    assert (both_empty.status, both_empty.flags, both_empty.severity) == ("confirmed_absent", (), 0)
    assert (one_empty.status, one_empty.flags) == ("unlabeled", ("single_reader",))
    assert (nothing.status, nothing.flags) == ("unlabeled", ("no_reader",))
    assert summarize([both_empty, one_empty, nothing]) == {
        "confirmed": 0, "disagreement": 0, "single_a": 0, "single_b": 0, "unlabeled": 2, "confirmed_absent": 1,
    }


def test_file_quality_flags():
    outside = Box(505, 100, 517, 112)
    several = reading(BOX, BOX.translated(50, 50))
    tiny = Box.from_center(100, 100, 2)
    huge = Box.from_center(100, 100, 60)
    assert "box_outside_image" in compare_frame(0, reading(outside), reading(outside, who="b"), Thresholds(), **SIZE).flags
    assert "several_tip_boxes" in compare_frame(0, several, reading(BOX, who="b"), Thresholds(), **SIZE).flags
    result = compare_frame(0, reading(tiny), reading(huge, who="b"), Thresholds(), **SIZE)
    assert "implausible_size" in result.flags
    # A flag the LabelMe reader put on the reading is passed on.
    mismatch = reading(BOX, flags=("image_size_mismatch",))
    result = compare_frame(0, mismatch, reading(BOX, who="b"), Thresholds(), **SIZE)
    assert result.status == "confirmed" and result.flags == ("image_size_mismatch",)
    assert result.severity == FLAG_WEIGHTS["image_size_mismatch"]


def test_plausible_size_scales_with_the_frame_and_can_be_given_in_mm():
    box = Box.from_center(500, 500, 60)
    assert "implausible_size" not in compare_frame(0, reading(box), reading(box, who="b"), Thresholds(), height=1024, width=1024).flags
    in_mm = Thresholds(min_side_mm=1.0, max_side_mm=5.0)
    small = Box.from_center(100, 100, 8)  # 0.8 mm at 0.1 mm/px
    assert "implausible_size" in compare_frame(0, reading(small), reading(small, who="b"), in_mm, pixel_spacing_mm=0.1, **SIZE).flags
    assert "implausible_size" not in compare_frame(0, reading(small), reading(small, who="b"), in_mm, pixel_spacing_mm=0.25, **SIZE).flags


def test_thresholds_from_options_reject_unknown_keys():
    assert Thresholds.from_options({"min_iou": 0.2}, max_center_px=5, max_center_mm=None) == Thresholds(min_iou=0.2, max_center_px=5)
    with pytest.raises(BadInputError, match="max_centre_px"):
        Thresholds.from_options({"max_centre_px": 3})
    with pytest.raises(BadInputError):
        Thresholds(min_iou=-1)
    assert Thresholds().to_dict()["max_center_mm"] == 1.0


def test_compare_boxes_reports_all_measures():
    measures = compare_boxes(BOX, BOX.translated(0, 2), Thresholds(), pixel_spacing_mm=0.25)
    assert measures.center_distance_px == pytest.approx(2)
    assert measures.center_distance_mm == pytest.approx(0.5)
    assert measures.iou == pytest.approx(120 / 168)
    assert measures.size_ratio == 1 and measures.agree


def test_review_actions():
    disagreement = compare_frame(0, reading(BOX), reading(BOX.translated(20, 0), who="b"), Thresholds(), **SIZE)
    assert review_outcome(disagreement, "accept_a", "rev").box == BOX
    assert review_outcome(disagreement, "accept_b", "rev").source == "annotator_b"
    proposal = Proposal(Box.from_center(105, 100, 12), 0.8, "siamese-1")
    outcome = review_outcome(disagreement, "accept_proposal", "rev", proposal=proposal)
    assert (outcome.status, outcome.box, outcome.source) == ("adjudicated", proposal.box, "proposal")
    drawn = review_outcome(disagreement, "draw", "rev", box=Box(1, 2, 13, 14), height=512, width=512)
    assert drawn.box == Box(1, 2, 13, 14) and drawn.source == "reviewer"
    hidden = review_outcome(disagreement, "not_visible", "rev")
    assert hidden.box is None and not hidden.visible and hidden.status == "adjudicated"
    for edit in ("move", "resize"):  # a handle's edit is a drawn box, named for the record
        edited = review_outcome(disagreement, edit, "rev", box=Box(3, 2, 15, 14), height=512, width=512)
        assert (edited.box, edited.source) == (Box(3, 2, 15, 14), "reviewer")


def test_the_consensus_is_accepted_only_where_the_readers_agree():
    """The mean of two boxes 25 px apart lies on neither reader's tip: accepting it is refused, with the reasons."""
    close = compare_frame(0, reading(BOX), reading(BOX.translated(1.5, 0), who="b"), Thresholds(), **SIZE)
    assert review_outcome(close, "accept_consensus", "rev").box == close.consensus
    apart = compare_frame(0, reading(BOX), reading(BOX.translated(25, 0), who="b"), Thresholds(), **SIZE)
    with pytest.raises(BadInputError, match=r"disagree: centres 25.0 px apart \(at most 3.5 px\); IoU 0.00 "
                                            r"\(at least 0.3\); accept one reader's box"):
        review_outcome(apart, "accept_consensus", "rev", thresholds=Thresholds())
    with pytest.raises(BadInputError, match="disagree; accept one reader's box"):  # no thresholds given: no figures
        review_outcome(apart, "accept_consensus", "rev")
    bigger = compare_frame(0, reading(BOX), reading(Box.from_center(100, 100, 24), who="b"), Thresholds(), **SIZE,
                           pixel_spacing_mm=0.3)
    assert disagreement_reasons(bigger, Thresholds(), 0.3) == ["IoU 0.25 (at least 0.3)", "size ratio 2.00 (at most 1.6)"]
    assert disagreement_reasons(close, Thresholds()) == []
    assert refusal(apart, "accept_consensus", "rev", thresholds=Thresholds()).startswith("annotators A and B disagree")
    assert refusal(close, "accept_consensus", "rev") is None
    assert refusal(apart, "draw", "rev") is None  # a box action is not asked without its box


def test_impossible_review_actions_raise():
    only_b = compare_frame(0, None, reading(BOX, who="b"), Thresholds(), **SIZE)
    with pytest.raises(BadInputError, match="annotator A drew no box"):
        review_outcome(only_b, "accept_a", "rev")
    with pytest.raises(BadInputError, match="no consensus"):
        review_outcome(only_b, "accept_consensus", "rev")
    with pytest.raises(BadInputError, match="no tracker proposal"):
        review_outcome(only_b, "accept_proposal", "rev")
    with pytest.raises(BadInputError, match="needs a box"):
        review_outcome(only_b, "draw", "rev")
    with pytest.raises(BadInputError, match="outside"):
        review_outcome(only_b, "draw", "rev", box=Box(600, 600, 612, 612), height=512, width=512)
    with pytest.raises(BadInputError, match="unknown review action"):
        review_outcome(only_b, "accept_c", "rev")
    with pytest.raises(BadInputError, match="reviewer's name"):
        review_outcome(only_b, "accept_b", " ")


def test_second_reader_must_be_a_different_person():
    only_b = compare_frame(0, None, reading(BOX, who="b"), Thresholds(), **SIZE)
    outcome = review_outcome(only_b, "confirm", "dr_jones", annotator_a="dr_smith", annotator_b="dr_brown")
    assert (outcome.status, outcome.box, outcome.source) == ("second_reader", BOX, "annotator_b")
    with pytest.raises(BadInputError, match="cannot confirm"):
        review_outcome(only_b, "confirm", "Dr_Brown ", annotator_a="dr_smith", annotator_b="dr_brown")
    absent_once = compare_frame(0, reading(), None, Thresholds(), **SIZE)
    outcome = review_outcome(absent_once, "confirm", "dr_jones", annotator_a="dr_smith", annotator_b="dr_brown")
    assert outcome.status == "second_reader" and outcome.box is None and not outcome.visible
    confirmed = compare_frame(0, reading(BOX), reading(BOX, who="b"), Thresholds(), **SIZE)
    with pytest.raises(BadInputError, match="exactly one reading"):
        review_outcome(confirmed, "confirm", "dr_jones")


def test_a_reader_cannot_adjudicate_for_their_own_box_but_may_take_the_other_one():
    apart = compare_frame(0, reading(BOX), reading(BOX.translated(25, 0), who="b"), Thresholds(), **SIZE)
    people = {"annotator_a": "dr_smith", "annotator_b": "dr_brown"}
    with pytest.raises(BadInputError, match="dr_smith drew this box and cannot adjudicate"):
        review_outcome(apart, "accept_a", "dr_smith", **people)
    with pytest.raises(BadInputError, match="cannot adjudicate"):
        review_outcome(apart, "accept_b", " Dr_Brown", **people)
    conceded = review_outcome(apart, "accept_b", "dr_smith", **people)  # A agrees with B: two people
    assert (conceded.status, conceded.box, conceded.source) == ("adjudicated", BOX.translated(25, 0), "annotator_b")
    assert review_outcome(apart, "accept_a", "dr_jones", **people).box == BOX


def test_severity_orders_by_flag_weight():
    assert severity(["disagreement"]) > severity(["needs_rereview"]) > severity(["single_reader"])
    assert severity(["single_reader"]) > severity(["tracker_deviation"]) > severity(["low_confidence"])
    assert severity(["low_confidence"]) > severity(["box_outside_image"]) > severity(["no_reader"]) > severity([]) == 0
