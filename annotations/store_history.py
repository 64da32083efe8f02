"""Undo and redo, per reviewer and case: one decision, or one batch taken together, at a time.

Both run inside the caller's transaction (``annotations.store.Workspace`` opens it). Decisions
are never deleted: undo marks them undone (with the frame revision right after, so that redo
can tell whether anyone changed the frame since), redo brings them back. A batch
(``Workspace.decide_batch``) shares a batch number and is taken back, and brought back, whole.
"""

from __future__ import annotations

from typing import Callable

from annotations.errors import ConflictError
from annotations.store_records import FrameState, current_decision, now, write_audit
from annotations.store_review import bump_case
from annotations.store_state import state_record

StateIn = Callable[[object, str, int], FrameState]  # (connection, case, frame) -> the frame's state


def latest_in_force(connection, case_row, reviewer: str):
    return connection.execute(
        "SELECT d.*, f.frame AS frame FROM decisions d JOIN frames f ON f.id = d.frame_id "
        "WHERE f.case_id = ? AND d.reviewer = ? AND d.undone_at IS NULL ORDER BY d.id DESC LIMIT 1",
        (case_row["id"], reviewer),
    ).fetchone()


def taken_with(connection, decision) -> list:
    """The decisions in force taken with ``decision`` (itself alone when it was no batch), in id order."""
    if decision["batch"] is None:
        return [decision]
    return connection.execute(
        "SELECT d.*, f.frame AS frame FROM decisions d JOIN frames f ON f.id = d.frame_id "
        "WHERE d.batch = ? AND d.undone_at IS NULL ORDER BY d.id",
        (decision["batch"],),
    ).fetchall()


def latest_undone(connection, case_row, reviewer: str):
    return connection.execute(
        "SELECT d.*, f.frame AS frame, f.revision AS revision FROM decisions d JOIN frames f ON f.id = d.frame_id "
        "WHERE f.case_id = ? AND d.reviewer = ? AND d.undone_at IS NOT NULL AND d.redo_closed = 0 "
        "ORDER BY d.undo_seq DESC LIMIT 1",
        (case_row["id"], reviewer),
    ).fetchone()


def undone_with(connection, case_row, decision) -> list:
    """The decisions one undo took back with ``decision`` (they share its undo_seq), in id order."""
    return connection.execute(
        "SELECT d.*, f.frame AS frame, f.revision AS revision FROM decisions d JOIN frames f ON f.id = d.frame_id "
        "WHERE f.case_id = ? AND d.undo_seq = ? AND d.redo_closed = 0 ORDER BY d.id",
        (case_row["id"], decision["undo_seq"]),
    ).fetchall()


def history_in(connection, case_row, reviewer: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(frames an undo would take back, frames a redo would bring back)."""
    latest = latest_in_force(connection, case_row, reviewer)
    undo = () if latest is None else tuple(d["frame"] for d in taken_with(connection, latest))
    undone = latest_undone(connection, case_row, reviewer)
    redo = () if undone is None else tuple(d["frame"] for d in undone_with(connection, case_row, undone))
    return undo, redo


def undo_in(connection, case_row, reviewer: str, state_in: StateIn) -> list[FrameState]:
    """Take back the reviewer's latest decision (or batch) in force; returns the frames' new states
    ([] when there is nothing to undo). ConflictError when someone decided one of the frames since."""
    case = case_row["name"]
    latest = latest_in_force(connection, case_row, reviewer)
    if latest is None:
        return []
    decisions = taken_with(connection, latest)
    for decision in decisions:
        current = current_decision(connection, decision["frame_id"])
        if current["id"] != decision["id"]:
            raise ConflictError(f"frame {decision['frame']} was decided again by {current['reviewer']} after your "
                                "decision; undo there is theirs", f"case {case}")
    sequence = connection.execute("SELECT COALESCE(MAX(undo_seq), 0) + 1 FROM decisions").fetchone()[0]
    bump_case(connection, case_row["id"])
    states = []
    for decision in decisions:
        frame = decision["frame"]
        before = state_in(connection, case, frame)
        connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (decision["frame_id"],))
        connection.execute("UPDATE decisions SET undone_at = ?, undo_seq = ?, undo_revision = ? WHERE id = ?",
                           (now(), sequence, before.revision + 1, decision["id"]))
        after = state_in(connection, case, frame)
        write_audit(connection, reviewer, "undo", case, frame, state_record(before),
                    dict(state_record(after), undone_decision=decision["id"]))
        states.append(after)
    return states


def redo_in(connection, case_row, reviewer: str, state_in: StateIn) -> tuple[list[FrameState], ConflictError | None]:
    """Bring back the reviewer's most recently undone decision (or batch); returns the frames' new
    states and, when one of its frames changed since the undo, the conflict to raise once the closed
    redo chain is committed (nothing brought back)."""
    case = case_row["name"]
    undone = latest_undone(connection, case_row, reviewer)
    if undone is None:
        return [], None
    decisions = undone_with(connection, case_row, undone)
    changed = [d for d in decisions if d["revision"] != d["undo_revision"]]
    if changed:
        for decision in decisions:
            connection.execute("UPDATE decisions SET redo_closed = 1 WHERE id = ?", (decision["id"],))
        write_audit(connection, reviewer, "redo_refused", case, changed[0]["frame"], None, {"decision": changed[0]["id"]})
        return [], ConflictError(f"frame {changed[0]['frame']} changed since your undo; decide it again", f"case {case}")
    bump_case(connection, case_row["id"])
    states = []
    for decision in decisions:
        frame = decision["frame"]
        before = state_in(connection, case, frame)
        connection.execute("UPDATE decisions SET undone_at = NULL, undo_seq = NULL WHERE id = ?", (decision["id"],))
        connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (decision["frame_id"],))
        after = state_in(connection, case, frame)
        write_audit(connection, reviewer, "redo", case, frame, state_record(before),
                    dict(state_record(after), redone_decision=decision["id"]))
        states.append(after)
    return states, None
