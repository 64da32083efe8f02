"""The workspace: one SQLite file holding cases, readings, review decisions and an audit log.

A workspace is a folder with ``tiptrack.sqlite`` in it (schema and durability in
``annotations.schema``; how a frame's rows become its state in ``annotations.store_state``,
imports in ``annotations.store_import``). The source files it refers to are never modified.

Rules the store keeps:

* Each user action (an import, a decision, an undo, a redo, a batch of proposals) is
  one transaction, committed before the method returns: what a method acknowledged
  survives the process being killed.
* Readings are never overwritten: a changed annotator file supersedes the old reading.
  A decision stays in force when readings change under it, but it carries the checksums
  of the readings its reviewer saw; when those differ from the current ones the frame is
  flagged ``needs_rereview`` (and leaves the flag when a reviewer decides again).
* Decisions are never deleted; undo marks one as undone and redo brings it back, both
  recorded in the audit log, which triggers keep append-only. Decisions taken as a batch
  (``decide_batch``: all or none) are undone and redone as one.
* A tracker proposal is a reading of source ``tracker``, never a label: it becomes one
  only through ``decide(..., action="accept_proposal")``.

One connection is shared by all threads of a process behind a lock (viser runs its
callbacks in a thread pool); several processes may open the same workspace, SQLite's
locking serialises their writes (``BEGIN IMMEDIATE``).
"""

from __future__ import annotations

import json
import os
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from annotations.boxes import Box
from annotations.case_files import CaseFiles, SequenceFacts, read_case_files
from annotations.errors import BadInputError, ConflictError
from annotations.protocol import (
    ACCEPT_PROPOSAL,
    BOX_ACTIONS,
    FrameComparison,
    Thresholds,
    order_flags,
    refusal,
    review_outcome,
    same_person,
    summarize,
)
from annotations.readings import Problem, Reading
from annotations.reconciled import FrameLabel, ReconciledCase
from annotations.schema import DATABASE_NAME, connect, migrate
from annotations.store_import import import_into
from annotations.store_records import (
    AuditEntry,
    CaseInfo,
    FrameState,
    ImportResult,
    box_json,
    basis_of,
    boxes_json,
    case_thresholds,
    current_decision,
    default_user,
    now,
    write_audit,
)
from annotations.store_state import comparison_of, frame_rows, one_frame, state_of, state_record

__all__ = ["Workspace", "CaseInfo", "FrameState", "AuditEntry", "ImportResult", "SequenceFacts", "ConflictError"]


# --- the workspace ------------------------------------------------------------------
class Workspace:
    def __init__(self, folder: Path, connection):
        self.folder = folder
        self.path = folder / DATABASE_NAME
        self._connection = connection
        self._lock = threading.RLock()

    # --- opening ------------------------------------------------------------------
    @classmethod
    def open(cls, folder: str | os.PathLike, create: bool = False) -> "Workspace":
        folder = Path(folder)
        database = folder / DATABASE_NAME
        if not database.exists():
            if not create:
                raise BadInputError("not a tiptrack workspace (no tiptrack.sqlite; import a case first)", folder)
            if folder.exists() and not folder.is_dir():
                raise BadInputError("workspace path exists and is not a folder", folder)
            try:
                folder.mkdir(parents=True, exist_ok=True)
            except OSError as exc:  # a parent is a file, no permission
                raise BadInputError(f"cannot create the workspace folder ({exc.strerror or exc})", folder) from None
        connection = None
        try:
            connection = connect(database)
            migrate(connection, database)
        except Exception as exc:
            if connection is not None:  # a refused workspace keeps no file handle open
                connection.close()
            if isinstance(exc, BadInputError):
                raise
            # sqlite3.DatabaseError: not a database, locked for good, ...
            raise BadInputError(f"cannot open the workspace database ({exc})", database) from None
        return cls(folder, connection)

    def close(self) -> None:
        with self._lock:
            self._connection.close()

    def __enter__(self) -> "Workspace":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def _transaction(self):
        """One user action: BEGIN IMMEDIATE ... COMMIT, rolled back on any error."""
        with self._lock:
            connection = self._connection
            connection.execute("BEGIN IMMEDIATE")
            try:
                yield connection
            except BaseException:
                connection.execute("ROLLBACK")
                raise
            connection.execute("COMMIT")

    @contextmanager
    def _reading(self):
        """A consistent snapshot for a read-only query."""
        with self._lock:
            connection = self._connection
            connection.execute("BEGIN")
            try:
                yield connection
            finally:
                connection.execute("COMMIT")

    # --- cases --------------------------------------------------------------------
    def cases(self) -> list[CaseInfo]:
        with self._reading() as connection:
            rows = connection.execute("SELECT * FROM cases ORDER BY name").fetchall()
        return [self._case_info(row) for row in rows]

    def case(self, name: str) -> CaseInfo:
        with self._reading() as connection:
            return self._case_info(self._case_row(connection, name))

    @staticmethod
    def _case_info(row) -> CaseInfo:
        return CaseInfo(
            name=row["name"],
            sequence_path=row["sequence_path"],
            a_dir=row["a_dir"],
            b_dir=row["b_dir"],
            annotator_a=row["annotator_a"],
            annotator_b=row["annotator_b"],
            frames=row["frames"],
            height=row["height"],
            width=row["width"],
            pixel_spacing_mm=row["pixel_spacing_mm"],
            spacing_source=row["spacing_source"],
            frame_time_ms=row["frame_time_ms"],
            thresholds=case_thresholds(row),
            labels=tuple(json.loads(row["labels"])),
            problems=tuple(Problem(**item) for item in json.loads(row["problems"])),
        )

    @staticmethod
    def _case_row(connection, name: str):
        row = connection.execute("SELECT * FROM cases WHERE name = ?", (name,)).fetchone()
        if row is None:
            raise BadInputError(f"no case named {name!r} in this workspace", "case")
        return row

    # --- import -------------------------------------------------------------------
    def import_case(
        self,
        name: str,
        sequence_path: str | os.PathLike,
        a_dir: str | os.PathLike,
        b_dir: str | os.PathLike,
        thresholds: Thresholds | None = None,
        labels: Sequence[str] = ("tip",),
        pixel_spacing_mm: float | None = None,
        *,
        annotator_a: str | None = None,
        annotator_b: str | None = None,
        imported_by: str | None = None,
    ) -> ImportResult:
        """Add a case, or bring it up to date with its files (idempotent).

        ``annotator_a``/``annotator_b`` name the people behind the folders (default: the
        folder names); a second reader must be someone else. ``thresholds`` None keeps a
        re-imported case's thresholds (defaults for a new case).
        """
        files = read_case_files(sequence_path, a_dir, b_dir, labels=labels, pixel_spacing_mm=pixel_spacing_mm)
        return self.import_files(name, files, thresholds=thresholds, labels=labels, annotator_a=annotator_a,
                                 annotator_b=annotator_b, imported_by=imported_by)

    def import_files(
        self,
        name: str,
        files: CaseFiles,
        *,
        thresholds: Thresholds | None = None,
        labels: Sequence[str] = ("tip",),
        annotator_a: str | None = None,
        annotator_b: str | None = None,
        imported_by: str | None = None,
    ) -> ImportResult:
        """``import_case`` for files already read with ``case_files.read_case_files``."""
        return self.import_readings(
            name,
            files.sequence,
            files.readings_a,
            files.readings_b,
            a_dir=str(files.a_dir),
            b_dir=str(files.b_dir),
            problems=files.problems,
            thresholds=thresholds,
            labels=labels,
            annotator_a=annotator_a or files.a_dir.name,
            annotator_b=annotator_b or files.b_dir.name,
            imported_by=imported_by,
        )

    def import_readings(
        self,
        name: str,
        facts: SequenceFacts,
        readings_a: dict[int, Reading],
        readings_b: dict[int, Reading],
        *,
        a_dir: str,
        b_dir: str,
        problems: Sequence[Problem] = (),
        thresholds: Thresholds | None = None,
        labels: Sequence[str] = ("tip",),
        annotator_a: str = "annotator_a",
        annotator_b: str = "annotator_b",
        imported_by: str | None = None,
    ) -> ImportResult:
        """``import_case`` once the files are read: the store's half of an import (one transaction)."""
        if not name or not str(name).strip():
            raise BadInputError("a case needs a name", "case")
        if same_person(annotator_a, annotator_b):
            raise BadInputError(f"annotator A and annotator B are both {annotator_a!r}; double confirmation needs two "
                                "readers (name them with --annotator-a / --annotator-b)", b_dir)
        with self._transaction() as connection:
            result = import_into(
                connection, name, facts, readings_a, readings_b, a_dir=a_dir, b_dir=b_dir, problems=problems,
                thresholds=thresholds, labels=labels, annotator_a=annotator_a, annotator_b=annotator_b,
                who=imported_by or default_user(),
            )
        result.summary = summarize(self.comparisons(name))
        return result

    # --- reading the state --------------------------------------------------------
    def frame_states(self, case: str) -> list[FrameState]:
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            thresholds = case_thresholds(case_row)
            return [state_of(case_row, thresholds, *item) for item in frame_rows(connection, case_row)]

    def frame_state(self, case: str, frame: int) -> FrameState:
        with self._reading() as connection:
            return self._frame_state_in(connection, case, frame)

    def _frame_state_in(self, connection, case: str, frame: int) -> FrameState:
        case_row = self._case_row(connection, case)
        return state_of(case_row, case_thresholds(case_row), *one_frame(connection, case_row, frame))

    def review_queue(self, case: str) -> list[FrameState]:
        """Frames that need a reviewer, most severe first (then in frame order)."""
        states = [state for state in self.frame_states(case) if state.severity > 0]
        return sorted(states, key=lambda state: (-state.severity, state.frame))

    def comparisons(self, case: str) -> list[FrameComparison]:
        """The protocol's verdicts, ignoring review (what ``reconcile`` would say)."""
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            thresholds = case_thresholds(case_row)
            result = []
            for frame_row, readings, _ in frame_rows(connection, case_row):
                result.append(comparison_of(case_row, thresholds, frame_row["frame"], readings))
            return result

    # --- review -------------------------------------------------------------------
    def decide(
        self,
        case: str,
        frame: int,
        reviewer: str,
        action: str,
        box: Box | None = None,
        reason: str | None = None,
        expected_revision: int | None = None,
    ) -> FrameState:
        """Record one review decision; returns the frame's new state (``decision_id`` set).

        ConflictError when ``expected_revision`` is given and the frame changed since;
        BadInputError when the action is impossible on this frame.
        """
        reviewer = (reviewer or "").strip()
        if box is not None and not isinstance(box, Box):
            try:
                box = Box.from_list(list(box))
            except (TypeError, ValueError) as exc:
                raise BadInputError(f"not a box: {exc}", f"frame {frame}") from None
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            return self._record_decision(connection, case_row, frame, reviewer, action, box, reason, expected_revision)

    def decide_batch(self, case: str, reviewer: str, action: str, revisions: Mapping[int, int],
                     reason: str | None = None) -> list[FrameState]:
        """The same decision (one that takes no box) on every frame of ``revisions``, which maps each
        frame to the revision its reviewer saw: all of them or none, in one transaction, as one batch
        that ``undo`` takes back and ``redo`` brings back as a whole. Returns the new states in frame order.

        ConflictError (naming the frames) when any of them changed since; BadInputError when the action
        is impossible on any of them.
        """
        reviewer = (reviewer or "").strip()
        if not revisions:
            raise BadInputError("a batch needs at least one frame", f"case {case}")
        if action in BOX_ACTIONS:
            raise BadInputError(f"{action} needs a box per frame and cannot be taken as a batch", f"case {case}")
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            frames = sorted(int(frame) for frame in revisions)
            marks = ",".join("?" * len(frames))
            current = dict(connection.execute(
                f"SELECT frame, revision FROM frames WHERE case_id = ? AND frame IN ({marks})", (case_row["id"], *frames)
            ).fetchall())
            missing = [frame for frame in frames if frame not in current]
            if missing:
                raise BadInputError(f"case {case!r} has no frame {missing[0]} (frames 0..{case_row['frames'] - 1})", "frame")
            changed = [frame for frame in frames if current[frame] != revisions[frame]]
            if changed:
                shown = ", ".join(str(frame) for frame in changed[:8]) + (" ..." if len(changed) > 8 else "")
                raise ConflictError(f"{len(changed)} of the {len(frames)} frames changed since you saw them (frames {shown})",
                                    f"case {case}")
            batch = connection.execute("SELECT COALESCE(MAX(batch), 0) + 1 FROM decisions").fetchone()[0]
            return [self._record_decision(connection, case_row, frame, reviewer, action, None, reason, None, batch=batch)
                    for frame in frames]

    def _record_decision(self, connection, case_row, frame: int, reviewer: str, action: str, box: Box | None,
                         reason: str | None, expected_revision: int | None, batch: int | None = None) -> FrameState:
        """``decide`` inside the caller's transaction."""
        case = case_row["name"]
        thresholds = case_thresholds(case_row)
        frame_row, readings, decision = one_frame(connection, case_row, frame)
        state = state_of(case_row, thresholds, frame_row, readings, decision)
        if expected_revision is not None and expected_revision != state.revision:
            raise ConflictError(
                f"frame {frame} changed since you saw it (revision {expected_revision}, now {state.revision}: "
                f"{state.status}{', by ' + state.decided_by if state.decided_by else ''})",
                f"case {case}",
            )
        outcome = review_outcome(
            comparison_of(case_row, thresholds, frame, readings), action, reviewer, box=box, proposal=state.proposal,
            annotator_a=case_row["annotator_a"], annotator_b=case_row["annotator_b"],
            height=case_row["height"], width=case_row["width"],
            thresholds=thresholds, pixel_spacing_mm=case_row["pixel_spacing_mm"],
        )
        frame_id = frame_row["id"]
        stamp = now()
        reading_id = None
        if action in BOX_ACTIONS:
            reading_id = connection.execute(
                "INSERT INTO readings (frame_id, source, boxes, reviewer, created_at) VALUES (?, 'reviewer', ?, ?, ?)",
                (frame_id, boxes_json([outcome.box]), reviewer, stamp),
            ).lastrowid
        elif action == ACCEPT_PROPOSAL:
            reading_id = readings["tracker"]["id"]  # review_outcome refused a frame without a proposal
        # A new decision ends the reviewer's redo chain in this case.
        connection.execute(
            "UPDATE decisions SET redo_closed = 1 WHERE reviewer = ? AND undone_at IS NOT NULL AND redo_closed = 0 "
            "AND frame_id IN (SELECT id FROM frames WHERE case_id = ?)",
            (reviewer, case_row["id"]),
        )
        connection.execute(
            "INSERT INTO decisions (frame_id, reviewer, action, status, box, visible, source, reason, reading_id, basis, "
            "created_at, batch) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                frame_id, reviewer, action, outcome.status, box_json(outcome.box), int(outcome.visible), outcome.source,
                reason, reading_id, json.dumps(basis_of(readings)), stamp, batch,
            ),
        )
        connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_id,))
        new_state = self._frame_state_in(connection, case, frame)
        write_audit(connection, reviewer, "decide", case, frame, state_record(state),
                    dict(state_record(new_state), action=action, reason=reason, batch=batch))
        return new_state

    def refusals(self, case: str, frame: int, reviewer: str, actions: Iterable[str]) -> dict[str, str]:
        """Why each of ``actions`` would be refused on this frame now ({action: reason}, the possible ones left
        out): the same check as ``decide``, nothing written. Box actions are not asked (they need the box)."""
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            thresholds = case_thresholds(case_row)
            frame_row, readings, decision = one_frame(connection, case_row, frame)
            state = state_of(case_row, thresholds, frame_row, readings, decision)
            comparison = comparison_of(case_row, thresholds, frame, readings)
        context = dict(proposal=state.proposal, annotator_a=case_row["annotator_a"], annotator_b=case_row["annotator_b"],
                       height=case_row["height"], width=case_row["width"], thresholds=thresholds,
                       pixel_spacing_mm=case_row["pixel_spacing_mm"])
        answers = {action: refusal(comparison, action, reviewer, **context) for action in actions}
        return {action: reason for action, reason in answers.items() if reason is not None}

    def history(self, case: str, reviewer: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(frames ``undo`` would take back, frames ``redo`` would bring back) for this reviewer in this case."""
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            latest = self._latest_in_force(connection, case_row, reviewer)
            undo = () if latest is None else tuple(m["frame"] for m in self._batch_of(connection, latest))
            undone = self._latest_undone(connection, case_row, reviewer)
            redo = () if undone is None else tuple(m["frame"] for m in self._undone_together(connection, case_row, undone))
        return undo, redo

    @staticmethod
    def _latest_in_force(connection, case_row, reviewer: str):
        return connection.execute(
            "SELECT d.*, f.frame AS frame FROM decisions d JOIN frames f ON f.id = d.frame_id "
            "WHERE f.case_id = ? AND d.reviewer = ? AND d.undone_at IS NULL ORDER BY d.id DESC LIMIT 1",
            (case_row["id"], reviewer),
        ).fetchone()

    @staticmethod
    def _batch_of(connection, decision) -> list:
        """The decisions in force taken with ``decision`` (itself alone when it was no batch), in id order."""
        if decision["batch"] is None:
            return [decision]
        return connection.execute(
            "SELECT d.*, f.frame AS frame FROM decisions d JOIN frames f ON f.id = d.frame_id "
            "WHERE d.batch = ? AND d.undone_at IS NULL ORDER BY d.id",
            (decision["batch"],),
        ).fetchall()

    @staticmethod
    def _latest_undone(connection, case_row, reviewer: str):
        return connection.execute(
            "SELECT d.*, f.frame AS frame, f.revision AS revision FROM decisions d JOIN frames f ON f.id = d.frame_id "
            "WHERE f.case_id = ? AND d.reviewer = ? AND d.undone_at IS NOT NULL AND d.redo_closed = 0 "
            "ORDER BY d.undo_seq DESC LIMIT 1",
            (case_row["id"], reviewer),
        ).fetchone()

    @staticmethod
    def _undone_together(connection, case_row, decision) -> list:
        """The decisions one undo took back with ``decision`` (they share its undo_seq), in id order."""
        return connection.execute(
            "SELECT d.*, f.frame AS frame, f.revision AS revision FROM decisions d JOIN frames f ON f.id = d.frame_id "
            "WHERE f.case_id = ? AND d.undo_seq = ? AND d.redo_closed = 0 ORDER BY d.id",
            (case_row["id"], decision["undo_seq"]),
        ).fetchall()

    def undo(self, case: str, reviewer: str) -> FrameState | None:
        """Take back the reviewer's latest decision in force in this case (None: nothing to undo); a batch
        (``decide_batch``) is taken back as a whole, and the state of its first frame returned.

        ConflictError when someone else has decided that frame (any frame of the batch) since.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            latest = self._latest_in_force(connection, case_row, reviewer)
            if latest is None:
                return None
            decisions = self._batch_of(connection, latest)
            for decision in decisions:
                current = current_decision(connection, decision["frame_id"])
                if current["id"] != decision["id"]:
                    raise ConflictError(
                        f"frame {decision['frame']} was decided again by {current['reviewer']} after your decision; "
                        "undo there is theirs",
                        f"case {case}",
                    )
            sequence = connection.execute("SELECT COALESCE(MAX(undo_seq), 0) + 1 FROM decisions").fetchone()[0]
            states = []
            for decision in decisions:
                frame = decision["frame"]
                before = self._frame_state_in(connection, case, frame)
                connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (decision["frame_id"],))
                connection.execute(
                    "UPDATE decisions SET undone_at = ?, undo_seq = ?, undo_revision = ? WHERE id = ?",
                    (now(), sequence, before.revision + 1, decision["id"]),
                )
                after = self._frame_state_in(connection, case, frame)
                write_audit(connection, reviewer, "undo", case, frame, state_record(before),
                            dict(state_record(after), undone_decision=decision["id"]))
                states.append(after)
        return states[0]

    def redo(self, case: str, reviewer: str) -> FrameState | None:
        """Bring back the reviewer's most recently undone decision, or batch (None: nothing to redo); returns
        the state of its (first) frame.

        ConflictError when the frame (any frame of the batch) changed since the undo.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            undone = self._latest_undone(connection, case_row, reviewer)
            if undone is None:
                return None
            decisions = self._undone_together(connection, case_row, undone)
            changed = [d for d in decisions if d["revision"] != d["undo_revision"]]
            states, conflict = [], None
            if changed:
                for decision in decisions:
                    connection.execute("UPDATE decisions SET redo_closed = 1 WHERE id = ?", (decision["id"],))
                write_audit(connection, reviewer, "redo_refused", case, changed[0]["frame"], None,
                            {"decision": changed[0]["id"]})
                # Commit the closed redo chain, then tell the reviewer.
                conflict = ConflictError(f"frame {changed[0]['frame']} changed since your undo; decide it again",
                                         f"case {case}")
            for decision in [] if changed else decisions:
                frame = decision["frame"]
                before = self._frame_state_in(connection, case, frame)
                connection.execute("UPDATE decisions SET undone_at = NULL, undo_seq = NULL WHERE id = ?", (decision["id"],))
                connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (decision["frame_id"],))
                after = self._frame_state_in(connection, case, frame)
                write_audit(connection, reviewer, "redo", case, frame, state_record(before),
                            dict(state_record(after), redone_decision=decision["id"]))
                states.append(after)
        if conflict is not None:
            raise conflict
        return states[0]

    def data_version(self) -> int:
        """A number that changes whenever another connection (another process) commits to this workspace."""
        with self._lock:
            return self._connection.execute("PRAGMA data_version").fetchone()[0]

    # --- tracker proposals --------------------------------------------------------
    def store_proposals(self, case: str, model_version: str, proposals: Iterable) -> int:
        """Store tracker proposals ``(frame, Box | None, confidence, flags)``; returns how many changed.

        Each replaces the frame's previous proposal; flags (low_confidence, tracker_deviation,
        forward_backward_disagreement, ...) join the frame's flags. Never a label.
        """
        if not model_version:
            raise BadInputError("proposals need the tracker's model version", "proposals")
        stored = 0
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            frame_ids = {
                row["frame"]: row["id"]
                for row in connection.execute("SELECT id, frame FROM frames WHERE case_id = ?", (case_row["id"],))
            }
            stamp = now()
            for item in proposals:
                frame, box, confidence, flags = item
                if frame not in frame_ids:
                    raise BadInputError(f"proposal for frame {frame}, the case has frames 0..{case_row['frames'] - 1}", "proposals")
                if confidence is not None and not 0.0 <= float(confidence) <= 1.0:
                    raise BadInputError(f"confidence {confidence} is outside [0, 1] (frame {frame})", "proposals")
                record = {
                    "boxes": [] if box is None else [box.as_list()],
                    "confidence": None if confidence is None else float(confidence),
                    "model_version": model_version,
                    "flags": list(order_flags(flags or ())),
                }
                current = connection.execute(
                    "SELECT * FROM readings WHERE frame_id = ? AND source = 'tracker' AND superseded_at IS NULL",
                    (frame_ids[frame],),
                ).fetchone()
                if current is not None:
                    old = {
                        "boxes": json.loads(current["boxes"]), "confidence": current["confidence"],
                        "model_version": current["model_version"], "flags": json.loads(current["flags"]),
                    }
                    if old == record:
                        continue
                    connection.execute("UPDATE readings SET superseded_at = ? WHERE id = ?", (stamp, current["id"]))
                connection.execute(
                    "INSERT INTO readings (frame_id, source, boxes, flags, model_version, confidence, created_at) "
                    "VALUES (?, 'tracker', ?, ?, ?, ?, ?)",
                    (frame_ids[frame], json.dumps(record["boxes"]), json.dumps(record["flags"]), model_version,
                     record["confidence"], stamp),
                )
                connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_ids[frame],))
                stored += 1
            if stored:
                write_audit(connection, f"tracker {model_version}", "store_proposals", case, None, None,
                            {"model_version": model_version, "frames": stored})
        return stored

    # --- views for exporters and reports ------------------------------------------
    def reconciled_cases(self) -> list[ReconciledCase]:
        result = []
        for info in self.cases():
            labels = []
            for state in self.frame_states(info.name):
                labels.append(FrameLabel(
                    frame=state.frame,
                    status=state.status,
                    box=state.box,
                    visible=state.visible,
                    frame_key=state.frame_key,
                    source=state.source,
                    reviewer=state.decided_by,
                    reason=state.reason,
                    flags=state.flags,
                ))
            result.append(ReconciledCase(
                name=info.name,
                sequence_path=info.sequence_path,
                frames=info.frames,
                height=info.height,
                width=info.width,
                pixel_spacing_mm=info.pixel_spacing_mm,
                spacing_source=info.spacing_source,
                frame_time_ms=info.frame_time_ms,
                labels=tuple(labels),
                thresholds=info.thresholds.to_dict(),
            ))
        return result

    def audit_log(self, case: str | None = None) -> list[AuditEntry]:
        with self._reading() as connection:
            if case is None:
                rows = connection.execute("SELECT * FROM audit_log ORDER BY id").fetchall()
            else:
                rows = connection.execute("SELECT * FROM audit_log WHERE case_name = ? ORDER BY id", (case,)).fetchall()
        return [
            AuditEntry(
                id=row["id"], at=row["at"], who=row["who"], action=row["action"], case=row["case_name"], frame=row["frame"],
                before=None if row["before"] is None else json.loads(row["before"]),
                after=None if row["after"] is None else json.loads(row["after"]),
            )
            for row in rows
        ]

    def row_counts(self) -> dict[str, int]:
        """Rows per table (for tests and diagnostics)."""
        with self._reading() as connection:
            return {
                table: connection.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0]
                for table in ("cases", "frames", "readings", "decisions", "audit_log")
            }
