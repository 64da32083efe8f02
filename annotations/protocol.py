"""The double-confirmation protocol: what two readings of one frame amount to.

Pure functions over two annotators' readings of a frame (``Reading`` or ``None``;
a ``Reading`` without boxes is a file that says "no tip here", ``None`` is no file
at all) and the ``Thresholds`` that say when two boxes agree.

Two boxes agree when all three hold:

* their centres are at most ``max_center_mm`` apart (``max_center_px`` when the
  pixel spacing is unknown): the tip position is what matters;
* their IoU is at least ``min_iou``. For ~12 px boxes IoU alone is far too strict
  (a 3 px diagonal shift of a 12 px box already gives IoU 0.39), so the default is low
  and the centre distance does the real work;
* their linear size ratio (sqrt of the larger area over the smaller) is at most
  ``max_size_ratio``.

Frame states before review: ``confirmed``, ``confirmed_absent``, ``disagreement``,
``single_a``, ``single_b``, ``unlabeled``. After review (see ``review_outcome``):
``adjudicated`` and ``second_reader``. A tracker proposal is never a reading: it
only becomes a label when a reviewer accepts it.

Severity orders a review queue: the sum of the weights of a frame's flags
(``FLAG_WEIGHTS``), plus up to 10 for how far apart two disagreeing readings are
(``10 * min(1, distance / (4 * max_center))``). So a disagreement (100+) comes
before a re-review of a changed decision (90), before a single reader (60), before
tracker doubts (40-50), before file-quality flags (20-30), before frames nobody read
(10); flags add up, so one reader's box against the other's explicit "no tip"
(disagreement + single_reader) comes first of all. Frames whose flags have all been
settled by a reviewer get severity 0, except ``needs_rereview``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Sequence

from annotations.boxes import Box, mean_box
from annotations.errors import BadInputError
from annotations.names import same_person
from annotations.readings import Reading

# --- states and flags -------------------------------------------------------------
CONFIRMED = "confirmed"
CONFIRMED_ABSENT = "confirmed_absent"
DISAGREEMENT = "disagreement"
SINGLE_A = "single_a"
SINGLE_B = "single_b"
UNLABELED = "unlabeled"
ADJUDICATED = "adjudicated"
SECOND_READER = "second_reader"

PROTOCOL_STATES = (CONFIRMED, CONFIRMED_ABSENT, DISAGREEMENT, SINGLE_A, SINGLE_B, UNLABELED)
REVIEW_STATES = (ADJUDICATED, SECOND_READER)
ALL_STATES = PROTOCOL_STATES + REVIEW_STATES

FLAG_DISAGREEMENT = "disagreement"
FLAG_SINGLE_READER = "single_reader"
FLAG_NO_READER = "no_reader"
FLAG_BOX_OUTSIDE_IMAGE = "box_outside_image"
FLAG_SEVERAL_TIP_BOXES = "several_tip_boxes"
FLAG_IMPLAUSIBLE_SIZE = "implausible_size"
FLAG_IMAGE_SIZE_MISMATCH = "image_size_mismatch"
FLAG_LOW_CONFIDENCE = "low_confidence"
FLAG_TRACKER_DEVIATION = "tracker_deviation"
FLAG_FORWARD_BACKWARD = "forward_backward_disagreement"
FLAG_RUN_MISSED_LABEL = "run_missed_label"  # the proposal's run ended off the next trusted label
FLAG_NEEDS_REREVIEW = "needs_rereview"
# One annotator's file is the other's (a link) or a byte-identical copy: read once, not twice.
FLAG_COPIED_READING = "copied_reading"

FLAG_WEIGHTS = {
    FLAG_DISAGREEMENT: 100.0,
    FLAG_COPIED_READING: 95.0,
    FLAG_NEEDS_REREVIEW: 90.0,
    FLAG_SINGLE_READER: 60.0,
    FLAG_TRACKER_DEVIATION: 50.0,
    FLAG_RUN_MISSED_LABEL: 48.0,
    FLAG_FORWARD_BACKWARD: 45.0,
    FLAG_LOW_CONFIDENCE: 40.0,
    FLAG_BOX_OUTSIDE_IMAGE: 30.0,
    FLAG_IMAGE_SIZE_MISMATCH: 30.0,
    FLAG_SEVERAL_TIP_BOXES: 25.0,
    FLAG_IMPLAUSIBLE_SIZE: 20.0,
    FLAG_NO_READER: 10.0,
}
KNOWN_FLAGS = frozenset(FLAG_WEIGHTS)
# Flags that a reader's file carries itself (set by the LabelMe reader) and are passed on.
READING_FLAGS = frozenset({FLAG_BOX_OUTSIDE_IMAGE, FLAG_SEVERAL_TIP_BOXES, FLAG_IMAGE_SIZE_MISMATCH, FLAG_IMPLAUSIBLE_SIZE})

# Review actions and what they need.
ACCEPT_A = "accept_a"
ACCEPT_B = "accept_b"
ACCEPT_CONSENSUS = "accept_consensus"
ACCEPT_PROPOSAL = "accept_proposal"
DRAW = "draw"
MOVE = "move"  # the label's box moved by its centre handle
RESIZE = "resize"  # the label's box resized by a corner handle
NOT_VISIBLE = "not_visible"
CONFIRM = "confirm"
BOX_ACTIONS = (DRAW, MOVE, RESIZE)  # the reviewer gives the box; the three differ only in the record
REVIEW_ACTIONS = (ACCEPT_A, ACCEPT_B, ACCEPT_CONSENSUS, ACCEPT_PROPOSAL, DRAW, MOVE, RESIZE, NOT_VISIBLE, CONFIRM)


# --- thresholds -------------------------------------------------------------------
@dataclass(frozen=True)
class Thresholds:
    """When two readings agree, and which box sizes are plausible. Every field configurable."""

    # Tuned on synthetic runs (annotations.evaluate_protocol): two careful readers' centres
    # are up to ~1.0 mm apart at the 99th percentile; gross errors are 6 mm or more off or
    # 2x the size. 1.0 mm is ~3.5 px at the usual 0.25-0.35 mm/px, hence the px default.
    max_center_mm: float = 1.0  # used when the pixel spacing is known
    max_center_px: float = 3.5  # used when it is not
    min_iou: float = 0.3
    max_size_ratio: float = 1.6  # sqrt(larger area / smaller area)
    # Plausible box sides, in px for a frame of ``reference_size`` (scaled with the frame).
    min_side_px: float = 4.0
    max_side_px: float = 40.0
    reference_size: int = 512
    # Plausible box sides in mm; when set and the spacing is known they replace the px bounds.
    min_side_mm: float | None = None
    max_side_mm: float | None = None

    def __post_init__(self) -> None:
        for item in fields(self):
            value = getattr(self, item.name)
            if value is None:
                continue
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value < 0:
                raise BadInputError(f"threshold {item.name} must be a non-negative number, got {value!r}", "thresholds")
        if self.max_size_ratio < 1:
            raise BadInputError(f"max_size_ratio must be at least 1, got {self.max_size_ratio}", "thresholds")
        if self.min_iou > 1:
            raise BadInputError(f"min_iou must be at most 1, got {self.min_iou}", "thresholds")
        if self.reference_size <= 0:
            raise BadInputError("reference_size must be positive", "thresholds")

    @classmethod
    def from_options(cls, options: dict | None = None, **overrides) -> "Thresholds":
        """Defaults updated by ``options`` (a dict, e.g. from a config) and keyword overrides.

        Unknown keys are an error, not a silent default; a value of None keeps the default.
        """
        merged = dict(options or {})
        merged.update(overrides)
        known = {item.name for item in fields(cls)}
        unknown = sorted(set(merged) - known)
        if unknown:
            raise BadInputError(f"unknown threshold(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}", "thresholds")
        return cls(**{key: value for key, value in merged.items() if value is not None})

    def to_dict(self) -> dict:
        return asdict(self)

    def center_limit(self, pixel_spacing_mm: float | None) -> tuple[float, str]:
        """The centre-distance limit and its unit ("mm" or "px") for this spacing."""
        if pixel_spacing_mm:
            return self.max_center_mm, "mm"
        return self.max_center_px, "px"

    def distance_and_limit(
        self, distance_px: float | None, distance_mm: float | None, pixel_spacing_mm: float | None
    ) -> tuple[float | None, float]:
        """A centre distance in the unit its limit is judged in (see ``center_limit``), and the limit."""
        limit, unit = self.center_limit(pixel_spacing_mm)
        return (distance_mm if unit == "mm" else distance_px), limit

    def side_limits_px(self, height: int, width: int, pixel_spacing_mm: float | None) -> tuple[float, float]:
        """Plausible box sides in px for a frame of this size."""
        if pixel_spacing_mm and self.min_side_mm is not None and self.max_side_mm is not None:
            return self.min_side_mm / pixel_spacing_mm, self.max_side_mm / pixel_spacing_mm
        scale = max(height, width) / self.reference_size
        return self.min_side_px * scale, self.max_side_px * scale


# --- comparison of two boxes -------------------------------------------------------
def size_ratio(a: Box, b: Box) -> float:
    """Linear size ratio >= 1: sqrt of the larger area over the smaller."""
    small, large = sorted((a.area, b.area))
    return math.sqrt(large / small)


@dataclass(frozen=True)
class BoxComparison:
    center_distance_px: float
    center_distance_mm: float | None
    iou: float
    size_ratio: float
    agree: bool


def compare_boxes(a: Box, b: Box, thresholds: Thresholds, pixel_spacing_mm: float | None = None) -> BoxComparison:
    distance_px = a.center_distance(b)
    distance_mm = distance_px * pixel_spacing_mm if pixel_spacing_mm else None
    distance, limit = thresholds.distance_and_limit(distance_px, distance_mm, pixel_spacing_mm)
    iou = a.iou(b)
    ratio = size_ratio(a, b)
    agree = distance <= limit and iou >= thresholds.min_iou and ratio <= thresholds.max_size_ratio
    return BoxComparison(distance_px, distance_mm, iou, ratio, agree)


# --- one frame --------------------------------------------------------------------
@dataclass(frozen=True)
class FrameComparison:
    """The protocol's verdict on one frame before any review."""

    frame: int
    status: str
    consensus: Box | None  # mean of A and B, whenever both drew a box (the label only when confirmed)
    a: Box | None
    b: Box | None
    center_distance_px: float | None
    center_distance_mm: float | None
    iou: float | None
    size_ratio: float | None
    flags: tuple[str, ...]
    severity: float
    a_file: bool = False  # A's file exists (with or without a tip shape)
    b_file: bool = False

    @property
    def box(self) -> Box | None:
        """The label this frame has without review: the consensus when confirmed."""
        return self.consensus if self.status == CONFIRMED else None

    def to_dict(self, ndigits: int = 2) -> dict:
        """The decision object of ``tiptrack reconcile`` (keys as in the contract)."""
        def number(value):
            return None if value is None else round(float(value), ndigits)

        def box(value):
            return None if value is None else value.as_list(ndigits)

        return {
            "frame": self.frame,
            "status": self.status,
            "box": box(self.box),
            "a": box(self.a),
            "b": box(self.b),
            "center_distance_px": number(self.center_distance_px),
            "center_distance_mm": number(self.center_distance_mm),
            "iou": None if self.iou is None else round(float(self.iou), 3),
            "flags": list(self.flags),
        }


def order_flags(flags) -> tuple[str, ...]:
    """Unique flags, most severe first (unknown ones last, alphabetically)."""
    unique = set(flags)
    return tuple(sorted(unique, key=lambda f: (-FLAG_WEIGHTS.get(f, 0.0), f)))


def severity(flags, center_distance: float | None = None, center_limit: float | None = None) -> float:
    """Review priority of a frame: see the module docstring for the ordering."""
    value = sum(FLAG_WEIGHTS.get(flag, 5.0) for flag in set(flags))
    if FLAG_DISAGREEMENT in flags and center_distance is not None and center_limit:
        value += 10.0 * min(1.0, center_distance / (4.0 * center_limit))
    return round(value, 3)


def _reading_flags(reading: Reading | None, height: int, width: int, side_limits: tuple[float, float]) -> set[str]:
    if reading is None:
        return set()
    flags = {flag for flag in reading.flags if flag in KNOWN_FLAGS}
    if len(reading.boxes) > 1:
        flags.add(FLAG_SEVERAL_TIP_BOXES)
    box = reading.box
    if box is not None:
        if not box.is_inside(width, height):
            flags.add(FLAG_BOX_OUTSIDE_IMAGE)
        low, high = side_limits
        if min(box.width, box.height) < low or max(box.width, box.height) > high:
            flags.add(FLAG_IMPLAUSIBLE_SIZE)
    return flags


def compare_frame(
    frame: int,
    a: Reading | None,
    b: Reading | None,
    thresholds: Thresholds,
    *,
    height: int,
    width: int,
    pixel_spacing_mm: float | None = None,
    extra_flags=(),
) -> FrameComparison:
    """The protocol state, consensus, measures and flags of one frame.

    ``extra_flags`` are flags known from elsewhere (a rejected file of this frame).
    """
    side_limits = thresholds.side_limits_px(height, width, pixel_spacing_mm)
    flags = _reading_flags(a, height, width, side_limits) | _reading_flags(b, height, width, side_limits)
    flags |= set(extra_flags)
    box_a = a.box if a is not None else None
    box_b = b.box if b is not None else None
    consensus = distance_px = distance_mm = iou = ratio = None

    if box_a is not None and box_b is not None:
        measures = compare_boxes(box_a, box_b, thresholds, pixel_spacing_mm)
        distance_px, distance_mm = measures.center_distance_px, measures.center_distance_mm
        iou, ratio = measures.iou, measures.size_ratio
        consensus = mean_box([box_a, box_b])
        if measures.agree:
            status = CONFIRMED
        else:
            status = DISAGREEMENT
            flags.add(FLAG_DISAGREEMENT)
    elif box_a is not None or box_b is not None:
        status = SINGLE_A if box_a is not None else SINGLE_B
        flags.add(FLAG_SINGLE_READER)
        other = b if box_a is not None else a
        if other is not None:
            # The other reader looked and said "no tip": that is a disagreement about presence.
            flags.add(FLAG_DISAGREEMENT)
    elif a is not None and b is not None:
        status = CONFIRMED_ABSENT
    else:
        status = UNLABELED
        flags.add(FLAG_SINGLE_READER if (a is not None or b is not None) else FLAG_NO_READER)

    distance, limit = thresholds.distance_and_limit(distance_px, distance_mm, pixel_spacing_mm)
    ordered = order_flags(flags)
    return FrameComparison(
        frame=frame,
        status=status,
        consensus=consensus,
        a=box_a,
        b=box_b,
        center_distance_px=distance_px,
        center_distance_mm=distance_mm,
        iou=iou,
        size_ratio=ratio,
        flags=ordered,
        severity=severity(ordered, distance, limit),
        a_file=a is not None,
        b_file=b is not None,
    )


def compare_sequence(
    frames: int,
    readings_a: dict[int, Reading],
    readings_b: dict[int, Reading],
    thresholds: Thresholds,
    *,
    height: int,
    width: int,
    pixel_spacing_mm: float | None = None,
    frame_flags: dict[int, tuple[str, ...]] | None = None,
) -> list[FrameComparison]:
    """One comparison per frame, in frame order (``frame_flags``: extra flags per frame)."""
    frame_flags = frame_flags or {}
    return [
        compare_frame(
            frame,
            readings_a.get(frame),
            readings_b.get(frame),
            thresholds,
            height=height,
            width=width,
            pixel_spacing_mm=pixel_spacing_mm,
            extra_flags=frame_flags.get(frame, ()),
        )
        for frame in range(frames)
    ]


def disagreement_reasons(comparison: FrameComparison, thresholds: Thresholds,
                         pixel_spacing_mm: float | None = None) -> list[str]:
    """Which agreement thresholds two readers' boxes miss, in words (empty when they agree or lack a box)."""
    if comparison.a is None or comparison.b is None:
        return []
    limit, unit = thresholds.center_limit(pixel_spacing_mm)
    distance = comparison.center_distance_mm if unit == "mm" else comparison.center_distance_px
    reasons = []
    if distance is not None and distance > limit:
        reasons.append(f"centres {distance:.1f} {unit} apart (at most {limit:g} {unit})")
    if comparison.iou is not None and comparison.iou < thresholds.min_iou:
        reasons.append(f"IoU {comparison.iou:.2f} (at least {thresholds.min_iou:g})")
    if comparison.size_ratio is not None and comparison.size_ratio > thresholds.max_size_ratio:
        reasons.append(f"size ratio {comparison.size_ratio:.2f} (at most {thresholds.max_size_ratio:g})")
    return reasons


def summarize(comparisons) -> dict[str, int]:
    """Counts of the six protocol states (every key present)."""
    counts = {state: 0 for state in (CONFIRMED, DISAGREEMENT, SINGLE_A, SINGLE_B, UNLABELED, CONFIRMED_ABSENT)}
    for item in comparisons:
        counts[item.status] = counts.get(item.status, 0) + 1
    return counts


# --- review -----------------------------------------------------------------------
@dataclass(frozen=True)
class Proposal:
    """A tracker's suggestion for a frame: never a label until a reviewer accepts it."""

    box: Box
    confidence: float
    model_version: str
    flags: tuple[str, ...] = ()


@dataclass(frozen=True)
class ReviewOutcome:
    status: str  # adjudicated or second_reader
    box: Box | None
    visible: bool
    source: str  # consensus, annotator_a, annotator_b, proposal, reviewer


def review_outcome(
    comparison: FrameComparison,
    action: str,
    reviewer: str,
    *,
    box: Box | None = None,
    proposal: Proposal | None = None,
    annotator_a: str | Sequence[str] | None = None,
    annotator_b: str | Sequence[str] | None = None,
    height: int | None = None,
    width: int | None = None,
    roles: frozenset[str] | None = None,
    thresholds: Thresholds | None = None,
    pixel_spacing_mm: float | None = None,
) -> ReviewOutcome:
    """What a reviewer's action makes of a frame; BadInputError when the action is impossible
    or not this reviewer's to take.

    ``annotator_a``/``annotator_b`` name the case's readers (a name, or every name that made
    that reading); ``roles`` are the reviewer's roles
    on the case from the roster (None: a workspace without a roster, where only the names
    are checked). A reader of this frame may not decide it, except by taking the other
    reader's box (agreeing with them): no one adjudicates, confirms, accepts a consensus on
    or marks "not visible" their own reading. Where the readings are copies of each other
    (``copied_reading``), both annotators count as its reader.

    The consensus is a label only where the readers agree: on a disagreement the mean of two
    boxes far apart lies on neither reader's tip, so accepting it is refused with the reasons
    (``thresholds`` and ``pixel_spacing_mm`` name them).
    """
    where = f"frame {comparison.frame}"
    if not reviewer or not reviewer.strip():
        raise BadInputError("a review decision needs the reviewer's name", where)
    if action not in REVIEW_ACTIONS:
        raise BadInputError(f"unknown review action {action!r}; known: {', '.join(REVIEW_ACTIONS)}", where)
    if action not in BOX_ACTIONS and box is not None:
        raise BadInputError(f"action {action} takes no box (use draw)", where)
    _check_not_own_reading(comparison, action, reviewer, annotator_a, annotator_b, roles or frozenset(), where)
    if roles is not None:
        _check_role(comparison, reviewer, roles, where)

    if action == ACCEPT_A:
        if comparison.a is None:
            raise BadInputError("annotator A drew no box on this frame", where)
        return ReviewOutcome(ADJUDICATED, comparison.a, True, "annotator_a")
    if action == ACCEPT_B:
        if comparison.b is None:
            raise BadInputError("annotator B drew no box on this frame", where)
        return ReviewOutcome(ADJUDICATED, comparison.b, True, "annotator_b")
    if action == ACCEPT_CONSENSUS:
        if comparison.consensus is None:
            raise BadInputError("there is no consensus: both annotators must have drawn a box", where)
        if comparison.status == DISAGREEMENT:
            reasons = disagreement_reasons(comparison, thresholds, pixel_spacing_mm) if thresholds else []
            detail = f": {'; '.join(reasons)}" if reasons else ""
            raise BadInputError(f"annotators A and B disagree{detail}; accept one reader's box or draw the label", where)
        return ReviewOutcome(ADJUDICATED, comparison.consensus, True, "consensus")
    if action == ACCEPT_PROPOSAL:
        if proposal is None:
            raise BadInputError("there is no tracker proposal for this frame", where)
        return ReviewOutcome(ADJUDICATED, proposal.box, True, "proposal")
    if action in BOX_ACTIONS:
        if box is None:
            raise BadInputError(f"{action} needs a box", where)
        if height is not None and width is not None:
            inside = box.clipped(width, height)
            if inside is None:
                raise BadInputError(f"box {box.as_list(1)} lies outside the {width}x{height} frame", where)
            box = inside  # a label never reaches past the image
        return ReviewOutcome(ADJUDICATED, box, True, "reviewer")
    if action == NOT_VISIBLE:
        return ReviewOutcome(ADJUDICATED, None, False, "reviewer")

    # confirm: a second, different person confirms the one reading there is.
    if comparison.status == SINGLE_A:
        reader, confirmed_box = "annotator_a", comparison.a
    elif comparison.status == SINGLE_B:
        reader, confirmed_box = "annotator_b", comparison.b
    elif comparison.status == UNLABELED and comparison.a_file != comparison.b_file:
        reader = "annotator_a" if comparison.a_file else "annotator_b"
        confirmed_box = None
    else:
        raise BadInputError(f"confirm needs exactly one reading; this frame is {comparison.status}", where)
    return ReviewOutcome(SECOND_READER, confirmed_box, confirmed_box is not None, reader)


def disputed(comparison: FrameComparison) -> bool:
    """Whether deciding this frame overrules an agreement or settles a disagreement (an adjudicator's call)."""
    return comparison.status in (CONFIRMED, CONFIRMED_ABSENT, DISAGREEMENT) or FLAG_DISAGREEMENT in comparison.flags


def _check_role(comparison: FrameComparison, reviewer: str, roles: frozenset[str], where: str) -> None:
    if "adjudicator" in roles:
        return
    if disputed(comparison):
        raise BadInputError(
            f"{reviewer} is not an adjudicator: only an adjudicator decides a frame whose readers "
            f"{'disagree' if comparison.status not in (CONFIRMED, CONFIRMED_ABSENT) else 'agreed'}", where)
    if "reviewer" not in roles:
        raise BadInputError(f"{reviewer} has no reviewer or adjudicator role in this workspace", where)


def _is_one_of(reviewer: str, names) -> bool:
    names = (names,) if names is None or isinstance(names, str) else names
    return any(same_person(reviewer, name) for name in names)


def _check_not_own_reading(comparison: FrameComparison, action: str, reviewer: str, annotator_a, annotator_b,
                           roles: frozenset[str], where: str) -> None:
    is_a = _is_one_of(reviewer, annotator_a) or "annotator_a" in roles
    is_b = _is_one_of(reviewer, annotator_b) or "annotator_b" in roles
    copied = FLAG_COPIED_READING in comparison.flags
    read_a = is_a and (comparison.a_file or copied)
    read_b = is_b and (comparison.b_file or copied)
    if not (read_a or read_b):
        return
    # Taking the other reader's box is agreeing with them: two people, as double confirmation wants.
    if not copied and ((read_a and not read_b and action == ACCEPT_B) or (read_b and not read_a and action == ACCEPT_A)):
        return
    side = "A" if read_a else "B"
    if action in (ACCEPT_A, ACCEPT_B) and not copied:
        raise BadInputError(f"{reviewer} drew this box and cannot adjudicate for it: another reviewer must", where)
    if action == CONFIRM:
        raise BadInputError(f"{reviewer} made this reading and cannot confirm it: a second reader must", where)
    what = {
        ACCEPT_CONSENSUS: "accept the consensus of",
        NOT_VISIBLE: "mark the tip not visible on",
        DRAW: "draw the label of",
        MOVE: "move the label of",
        RESIZE: "resize the label of",
        ACCEPT_PROPOSAL: "accept a proposal on",
    }.get(action, "adjudicate")
    copy_note = " (the two readings are copies of each other)" if copied else ""
    raise BadInputError(
        f"{reviewer} made reading {side} of this frame{copy_note} and cannot {what} their own reading: "
        "another reviewer must", where)


def refusal(comparison: FrameComparison, action: str, reviewer: str, **context) -> str | None:
    """Why ``action`` cannot apply to this frame, or None when it can (``review_outcome`` asked,
    nothing applied). Box actions are not asked: they need the box the reviewer draws."""
    if action in BOX_ACTIONS:
        return None
    try:
        review_outcome(comparison, action, reviewer, **context)
    except BadInputError as exc:
        return exc.reason
    return None
