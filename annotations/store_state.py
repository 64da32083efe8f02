"""How a frame's rows become what a reviewer sees.

A frame's current readings (annotators A and B, the tracker) and the decision in force,
read in bulk by ``frame_rows``, give the protocol's comparison (``comparison_of``) and
the ``FrameState`` (``state_of``): the label, its flags and severity, and whether the
decision was taken on other readings than the current ones (``needs_rereview``).
"""

from __future__ import annotations

import json

from annotations.boxes import Box
from annotations.errors import BadInputError
from annotations.protocol import (
    CONFIRMED,
    CONFIRMED_ABSENT,
    FLAG_NEEDS_REREVIEW,
    FrameComparison,
    Proposal,
    Thresholds,
    compare_frame,
    order_flags,
    severity,
)
from annotations.readings import BROWSER, LABELME, Reading, ReadingOrigin
from annotations.store_records import FrameState, basis_of, box_from_json, problem_flags


def reading_from_row(row, frame: int) -> Reading:
    """An annotator's reading row as the Reading the protocol compares."""
    return Reading(
        frame=frame,
        file=row["file"] or "",
        checksum=row["checksum"] or "",
        boxes=tuple(Box.from_list(b) for b in json.loads(row["boxes"])),
        flags=tuple(json.loads(row["flags"])),
    )


def origin_of(case_row, row, side: str) -> ReadingOrigin | None:
    """Who made an annotator's reading row and how: a file is the case's annotator's, a reading
    drawn in the browser (no file) its reader's."""
    if row is None:
        return None
    if row["file"] is None:
        return ReadingOrigin(reader=row["reviewer"] or case_row[side], origin=BROWSER, at=row["created_at"],
                             checksum=row["checksum"] or "")
    return ReadingOrigin(reader=case_row[side], origin=LABELME, file=row["file"], at=row["created_at"],
                         checksum=row["checksum"] or "")


def frame_rows(connection, case_row, frame: int | None = None):
    """(frame row, {source: its current reading row}, decision in force or None) per frame, in frame order."""
    query = "SELECT * FROM frames WHERE case_id = ?" + (" AND frame = ?" if frame is not None else "") + " ORDER BY frame"
    params = (case_row["id"],) if frame is None else (case_row["id"], frame)
    frames = connection.execute(query, params).fetchall()
    if frame is not None and not frames:
        raise BadInputError(f"case {case_row['name']!r} has no frame {frame} (frames 0..{case_row['frames'] - 1})", "frame")
    ids = [row["id"] for row in frames]
    readings: dict[int, dict[str, object]] = {i: {} for i in ids}
    decisions: dict[int, object] = {}
    for chunk_start in range(0, len(ids), 500):
        chunk = ids[chunk_start:chunk_start + 500]
        marks = ",".join("?" * len(chunk))
        for row in connection.execute(
            f"SELECT * FROM readings WHERE frame_id IN ({marks}) AND superseded_at IS NULL "
            "AND source IN ('annotator_a', 'annotator_b', 'tracker') ORDER BY id", chunk
        ):
            readings[row["frame_id"]][row["source"]] = row
        for row in connection.execute(
            f"SELECT * FROM decisions WHERE frame_id IN ({marks}) AND undone_at IS NULL ORDER BY id", chunk
        ):
            decisions[row["frame_id"]] = row  # the latest in force wins
    for row in frames:
        yield row, readings[row["id"]], decisions.get(row["id"])


def one_frame(connection, case_row, frame: int):
    """``frame_rows`` of one frame: (frame row, readings, decision in force)."""
    (item,) = frame_rows(connection, case_row, frame)
    return item


def comparison_of(case_row, thresholds: Thresholds, frame: int, readings: dict) -> FrameComparison:
    """The protocol's verdict on one frame from its current annotator readings."""
    a, b = readings.get("annotator_a"), readings.get("annotator_b")
    return compare_frame(
        frame,
        None if a is None else reading_from_row(a, frame),
        None if b is None else reading_from_row(b, frame),
        thresholds,
        height=case_row["height"],
        width=case_row["width"],
        pixel_spacing_mm=case_row["pixel_spacing_mm"],
        extra_flags=problem_flags(case_row["problems"], case_row["frames"]).get(frame, ()),
    )


def state_of(case_row, thresholds: Thresholds, frame_row, readings: dict, decision) -> FrameState:
    """What a reviewer sees of one frame, from its rows (see ``frame_rows``)."""
    frame = frame_row["frame"]
    comparison = comparison_of(case_row, thresholds, frame, readings)
    tracker = readings.get("tracker")
    proposal, tracker_flags = None, ()
    if tracker is not None:
        tracker_flags = tuple(json.loads(tracker["flags"]))
        boxes = json.loads(tracker["boxes"])
        if boxes:
            proposal = Proposal(Box.from_list(boxes[0]), tracker["confidence"], tracker["model_version"], tracker_flags)
    flags = list(comparison.flags) + list(tracker_flags)
    distance, limit = thresholds.distance_and_limit(
        comparison.center_distance_px, comparison.center_distance_mm, case_row["pixel_spacing_mm"]
    )

    common = dict(
        frame=frame, a=comparison.a, b=comparison.b, consensus=comparison.consensus, proposal=proposal,
        revision=frame_row["revision"], frame_key=frame_row["frame_key"], protocol_status=comparison.status,
        center_distance_px=comparison.center_distance_px, center_distance_mm=comparison.center_distance_mm,
        iou=comparison.iou,
        reading_a=origin_of(case_row, readings.get("annotator_a"), "annotator_a"),
        reading_b=origin_of(case_row, readings.get("annotator_b"), "annotator_b"),
    )
    if decision is None:
        ordered = order_flags(flags)
        return FrameState(
            status=comparison.status,
            box=comparison.box,
            flags=ordered,
            severity=severity(ordered, distance, limit),
            decided_by=None,
            reason=None,
            visible=comparison.status != CONFIRMED_ABSENT,
            source="consensus" if comparison.status == CONFIRMED else "none",
            **common,
        )
    stale = json.loads(decision["basis"]) != basis_of(readings)
    if stale:
        flags.append(FLAG_NEEDS_REREVIEW)
    ordered = order_flags(flags)
    return FrameState(
        status=decision["status"],
        box=box_from_json(decision["box"]),
        flags=ordered,
        # A decision settles the frame's flags until the readings change under it.
        severity=severity(ordered, distance, limit) if stale else 0.0,
        decided_by=decision["reviewer"],
        reason=decision["reason"],
        visible=bool(decision["visible"]),
        source=decision["source"],
        action=decision["action"],
        decision_id=decision["id"],
        **common,
    )


def state_record(state: FrameState) -> dict:
    """The part of a state the audit log keeps before and after an action."""
    return {
        "status": state.status,
        "box": None if state.box is None else state.box.as_list(),
        "visible": state.visible,
        "source": state.source,
        "decided_by": state.decided_by,
        "decision_id": state.decision_id,
        "revision": state.revision,
    }
