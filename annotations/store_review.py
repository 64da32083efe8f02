"""What people write into a workspace: review decisions and, from the browser, readings.

Both run inside the caller's transaction (``annotations.store.Workspace`` opens it). Who
acts is resolved against the roster first (``acting_person``): in a workspace with a
roster only its members act, under the roster's spelling of their name and with their
roles on the case; a workspace without one (made before rosters, or by scripts) checks
names only. The protocol (``annotations.protocol.review_outcome``) then decides whether
the action is this person's to take.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Sequence

from annotations import roster
from annotations.boxes import Box
from annotations.errors import BadInputError, ConflictError
from annotations.names import same_person
from annotations.protocol import ACCEPT_PROPOSAL, BOX_ACTIONS, refusal, review_outcome
from annotations.store_records import (
    ANNOTATORS,
    FrameState,
    basis_of,
    box_json,
    boxes_json,
    case_thresholds,
    now,
    reading_record,
    write_audit,
)
from annotations.store_state import comparison_of, one_frame, state_of

MAX_REASON_LENGTH = 2000


@dataclass(frozen=True)
class Person:
    name: str  # as the roster spells it (or as given, without a roster)
    roles: frozenset[str] | None  # roles on the case; None where the workspace has no roster


def acting_person(connection, name: str, case: str) -> Person:
    name = " ".join((name or "").split())
    if not name:
        raise BadInputError("a review decision needs the reviewer's name", "reviewer")
    if not roster.has_roster(connection):
        return Person(name, None)
    member = roster.find_reviewer(connection, name)
    if member is None:
        raise BadInputError(f"{name!r} is not in this workspace's roster (tiptrack reviewers add)", "reviewer")
    return Person(member.name, member.roles_on(case))


def bump_case(connection, case_id: int) -> None:
    """One more change to what the case's labels are made from (see ``Workspace.case_revision``)."""
    connection.execute("UPDATE cases SET revision = revision + 1 WHERE id = ?", (case_id,))


def check_revision(state: FrameState, expected_revision: int | None, case: str) -> None:
    if expected_revision is not None and expected_revision != state.revision:
        raise ConflictError(
            f"frame {state.frame} changed since you saw it (revision {expected_revision}, now {state.revision}: "
            f"{state.status}{', by ' + state.decided_by if state.decided_by else ''})",
            f"case {case}",
        )


def _protocol_context(case_row, readings, state: FrameState, person: Person) -> dict:
    """What ``review_outcome`` is told of a frame besides the readings: who read it, the reviewer's
    roles, the frame's size, the proposal, and the thresholds a refusal names."""
    annotator_a, annotator_b = (_readers(case_row, readings, side) for side in ANNOTATORS)
    return dict(proposal=state.proposal, annotator_a=annotator_a, annotator_b=annotator_b, height=case_row["height"],
                width=case_row["width"], roles=person.roles, thresholds=case_thresholds(case_row),
                pixel_spacing_mm=case_row["pixel_spacing_mm"])


def decide_in(connection, case_row, frame: int, reviewer: str, action: str, box: Box | None, reason: str | None,
              expected_revision: int | None, batch: int | None = None) -> tuple[FrameState, str]:
    """Record one decision (one of ``batch``, when taken with others); returns (the state before,
    the name it was recorded under)."""
    case = case_row["name"]
    if reason is not None and len(reason) > MAX_REASON_LENGTH:
        raise BadInputError(f"a reason has at most {MAX_REASON_LENGTH} characters, this one {len(reason)}", f"frame {frame}")
    person = acting_person(connection, reviewer, case)
    thresholds = case_thresholds(case_row)
    frame_row, readings, decision = one_frame(connection, case_row, frame)
    state = state_of(case_row, thresholds, frame_row, readings, decision)
    check_revision(state, expected_revision, case)
    outcome = review_outcome(comparison_of(case_row, thresholds, frame, readings), action, person.name, box=box,
                             **_protocol_context(case_row, readings, state, person))
    frame_id = frame_row["id"]
    stamp = now()
    reading_id = None
    if action in BOX_ACTIONS:
        reading_id = connection.execute(
            "INSERT INTO readings (frame_id, source, boxes, reviewer, created_at) VALUES (?, 'reviewer', ?, ?, ?)",
            (frame_id, boxes_json([outcome.box]), person.name, stamp),
        ).lastrowid
    elif action == ACCEPT_PROPOSAL:
        reading_id = readings["tracker"]["id"]  # review_outcome refused a frame without a proposal
    # A new decision ends the reviewer's redo chain in this case.
    connection.execute(
        "UPDATE decisions SET redo_closed = 1 WHERE reviewer = ? AND undone_at IS NOT NULL AND redo_closed = 0 "
        "AND frame_id IN (SELECT id FROM frames WHERE case_id = ?)",
        (person.name, case_row["id"]),
    )
    connection.execute(
        "INSERT INTO decisions (frame_id, reviewer, action, status, box, visible, source, reason, reading_id, basis, "
        "created_at, batch) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            frame_id, person.name, action, outcome.status, box_json(outcome.box), int(outcome.visible), outcome.source,
            reason, reading_id, json.dumps(basis_of(readings)), stamp, batch,
        ),
    )
    connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_id,))
    bump_case(connection, case_row["id"])
    return state, person.name


def refusals_in(connection, case_row, frame: int, reviewer: str, actions) -> dict[str, str]:
    """Why each of ``actions`` would be refused on this frame now ({action: reason}; the possible
    ones left out): the check ``decide_in`` makes, nothing written. Box actions are not asked."""
    try:
        person = acting_person(connection, reviewer, case_row["name"])
    except BadInputError as exc:  # not on the roster: nothing is theirs to decide
        return {action: exc.reason for action in actions if action not in BOX_ACTIONS}
    thresholds = case_thresholds(case_row)
    frame_row, readings, decision = one_frame(connection, case_row, frame)
    state = state_of(case_row, thresholds, frame_row, readings, decision)
    comparison = comparison_of(case_row, thresholds, frame, readings)
    context = _protocol_context(case_row, readings, state, person)
    answers = {action: refusal(comparison, action, person.name, **context) for action in actions}
    return {action: reason for action, reason in answers.items() if reason is not None}


def _readers(case_row, readings: dict, side: str) -> tuple[str, ...]:
    """Who made reading A (or B) of a frame: the case's annotator, and whoever saved it in the browser."""
    names = [case_row[side]]
    reading = readings.get(side)
    if reading is not None and reading["reviewer"]:
        names.append(reading["reviewer"])
    return tuple(names)


def _checked_reader(connection, case_row, reader: str, side: str, frame: int) -> Person:
    """The person saving or withdrawing a reading of ``side``: that annotator of the case (the roster's
    role, or the case's annotator name in a workspace without a roster)."""
    case = case_row["name"]
    if side not in ANNOTATORS:
        raise BadInputError(f"a reading is annotator_a's or annotator_b's, not {side!r}", f"frame {frame}")
    person = acting_person(connection, reader, case)
    if person.roles is not None:
        allowed = side in person.roles
    else:
        allowed = same_person(person.name, case_row[side])
    if not allowed:
        raise BadInputError(f"{person.name} is not annotator {side[-1].upper()} of case {case!r}", f"frame {frame}")
    return person


def check_reading(readings: dict, side: str, expected_reading: str | None, frame: int, case: str) -> None:
    """A reader's own check: their side's reading is still the one they saw (``expected_reading``, its
    checksum or NO_READING; None: not checked). The message names nothing of the other side."""
    if expected_reading is None:
        return
    current = readings.get(side)
    if ("" if current is None else current["checksum"] or "") != expected_reading:
        raise ConflictError(f"reading {side[-1].upper()} of frame {frame} changed since it was shown "
                            "(in another browser, or by an import)", f"case {case}")


def save_reading_in(connection, case_row, frame: int, reader: str, side: str, boxes: Sequence[Box],
                    expected_revision: int | None, expected_reading: str | None = None) -> tuple[FrameState, str]:
    """Store an annotator's reading drawn in the browser; returns (state before, the reader's name).

    ``side`` is ``annotator_a`` or ``annotator_b``; the reader must be that annotator of the
    case. The row is an annotator reading like an imported file's, with no file and the
    reader's name in ``reviewer``: that is what marks it as made in the browser, by them.
    """
    case = case_row["name"]
    person = _checked_reader(connection, case_row, reader, side, frame)
    boxes = [box if isinstance(box, Box) else Box.from_list(list(box)) for box in boxes]
    for box in boxes:
        if box.clipped(case_row["width"], case_row["height"]) is None:
            raise BadInputError(f"box {box.as_list(1)} lies outside the {case_row['width']}x{case_row['height']} frame",
                                f"frame {frame}")
    frame_row, readings, decision = one_frame(connection, case_row, frame)
    state = state_of(case_row, case_thresholds(case_row), frame_row, readings, decision)
    check_revision(state, expected_revision, case)
    check_reading(readings, side, expected_reading, frame, case)
    boxes_text = boxes_json(boxes)
    # A browser reading has no file; its checksum stands for its content, as a file's does.
    checksum = hashlib.sha256(f"{side}\0{person.name}\0{boxes_text}".encode("utf-8")).hexdigest()
    current = readings.get(side)
    stamp = now()
    if current is not None:
        if current["checksum"] == checksum and current["file"] is None:
            return state, person.name
        connection.execute("UPDATE readings SET superseded_at = ? WHERE id = ?", (stamp, current["id"]))
    connection.execute(
        "INSERT INTO readings (frame_id, source, checksum, boxes, reviewer, created_at) VALUES (?, ?, ?, ?, ?, ?)",
        (frame_row["id"], side, checksum, boxes_text, person.name, stamp),
    )
    connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_row["id"],))
    bump_case(connection, case_row["id"])
    write_audit(connection, person.name, "save_reading", case, frame,
                None if current is None else {side: reading_record(current)},
                {side: {"boxes": [b.as_list() for b in boxes], "checksum": checksum}})
    return state, person.name


def withdraw_reading_in(connection, case_row, frame: int, reader: str, side: str, expected_revision: int | None,
                        expected_reading: str | None = None) -> tuple[FrameState, str]:
    """Take back a reading its annotator made in the browser, leaving that side unread; returns
    (state before, the reader's name). A reading from a file is refused: it lives in the folder."""
    case = case_row["name"]
    person = _checked_reader(connection, case_row, reader, side, frame)
    frame_row, readings, decision = one_frame(connection, case_row, frame)
    state = state_of(case_row, case_thresholds(case_row), frame_row, readings, decision)
    check_revision(state, expected_revision, case)
    check_reading(readings, side, expected_reading, frame, case)
    current = readings.get(side)
    letter = side[-1].upper()
    if current is None:
        raise BadInputError(f"annotator {letter} has no reading of frame {frame} to take back", f"frame {frame}")
    if current["file"] is not None:
        raise BadInputError(f"reading {letter} of frame {frame} is the file {current['file']}: change or remove the "
                            "file, or draw over it", f"frame {frame}")
    connection.execute("UPDATE readings SET superseded_at = ? WHERE id = ?", (now(), current["id"]))
    connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_row["id"],))
    bump_case(connection, case_row["id"])
    write_audit(connection, person.name, "withdraw_reading", case, frame, {side: reading_record(current)}, None)
    return state, person.name
