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
  (``decide_batch``: all or none) are undone and redone as one (``annotations.store_history``).
* A tracker proposal is a reading of source ``tracker``, never a label: it becomes one
  only through ``decide(..., action="accept_proposal")``.

One connection is shared by all threads of a process behind a lock (viser runs its
callbacks in a thread pool); several processes may open the same workspace, SQLite's
locking serialises their writes (``BEGIN IMMEDIATE``).
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Mapping, Sequence

from annotations.boxes import Box
from annotations.case_files import CaseFiles, SequenceFacts, read_case_files
from annotations import roster
from annotations.errors import BadInputError, ConflictError, StorageError
from annotations.names import same_person
from annotations.protocol import (
    BOX_ACTIONS,
    FrameComparison,
    Thresholds,
    order_flags,
    summarize,
)
from annotations.readings import Problem, Reading
from annotations.reconciled import FrameLabel, ReconciledCase
from annotations.schema import DATABASE_NAME, connect, migrate
from annotations.roster import Reviewer, Role
from annotations.store_import import import_into
from annotations.store_records import (
    AuditEntry,
    CaseInfo,
    FrameState,
    ImportResult,
    case_thresholds,
    default_user,
    now,
    write_audit,
)
from annotations.store_history import history_in, redo_in, undo_in
from annotations.store_review import acting_person, decide_in, refusals_in, save_reading_in, withdraw_reading_in
from annotations.store_state import comparison_of, frame_rows, one_frame, state_of, state_record

__all__ = ["Workspace", "CaseInfo", "FrameState", "AuditEntry", "ImportResult", "SequenceFacts", "ConflictError",
           "Reviewer", "Role"]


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
        """One user action: BEGIN IMMEDIATE ... COMMIT, rolled back on any error.

        A database that cannot take the write (read-only, disk full, locked past the busy
        timeout, damaged) raises StorageError naming it: nothing of the action is kept, and
        the caller can say so instead of reporting it saved.
        """
        with self._lock, self._storage_errors("cannot save to the workspace"):
            connection = self._connection
            connection.execute("BEGIN IMMEDIATE")
            try:
                yield connection
            except BaseException:
                if connection.in_transaction:
                    connection.execute("ROLLBACK")
                raise
            connection.execute("COMMIT")

    @contextmanager
    def _reading(self):
        """A consistent snapshot for a read-only query."""
        with self._lock, self._storage_errors("cannot read the workspace"):
            connection = self._connection
            connection.execute("BEGIN")
            try:
                yield connection
            finally:
                if connection.in_transaction:
                    connection.execute("COMMIT")

    @contextmanager
    def _storage_errors(self, what: str):
        try:
            yield
        except sqlite3.Error as exc:
            raise StorageError(f"{what} ({exc})", self.path) from exc

    # --- cases --------------------------------------------------------------------
    def cases(self) -> list[CaseInfo]:
        with self._reading() as connection:
            rows = connection.execute("SELECT * FROM cases ORDER BY name").fetchall()
        return [self._case_info(row) for row in rows]

    def case(self, name: str) -> CaseInfo:
        with self._reading() as connection:
            return self._case_info(self._case_row(connection, name))

    def case_revision(self, name: str) -> int:
        """A counter of the changes to what the case's labels are made from: readings, thresholds,
        decisions, undos and redos (tracker proposals do not count)."""
        with self._reading() as connection:
            return self._case_row(connection, name)["revision"]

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
        """``import_case`` for files already read with ``case_files.read_case_files``.

        Without a name given, annotator A (B) is the roster's annotator A (B) of the case,
        else the folder's name.
        """
        with self._reading() as connection:
            holders = [roster.annotator_of(connection, name, side) for side in (roster.ANNOTATOR_A, roster.ANNOTATOR_B)]
        annotator_a = annotator_a or (holders[0].name if holders[0] else None)
        annotator_b = annotator_b or (holders[1].name if holders[1] else None)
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

    def frame_states_at(self, case: str) -> tuple[int, list[FrameState]]:
        """``frame_states`` and the ``case_revision`` they were read at, in one snapshot."""
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            thresholds = case_thresholds(case_row)
            return case_row["revision"], [state_of(case_row, thresholds, *item) for item in frame_rows(connection, case_row)]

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
        if box is not None and not isinstance(box, Box):
            try:
                box = Box.from_list(list(box))
            except (TypeError, ValueError, OverflowError) as exc:
                raise BadInputError(f"not a box: {exc}", f"frame {frame}") from None
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            state, who = decide_in(connection, case_row, frame, reviewer, action, box, reason, expected_revision)
            new_state = self._frame_state_in(connection, case, frame)
            write_audit(connection, who, "decide", case, frame, state_record(state),
                        dict(state_record(new_state), action=action, reason=reason))
        return new_state

    def save_reading(self, case: str, frame: int, reader: str, side: str, boxes: Sequence[Box],
                     expected_revision: int | None = None, *, expected_reading: str | None = None) -> FrameState:
        """Store annotator A's or B's reading of a frame, drawn in the browser (``side``:
        ``annotator_a`` or ``annotator_b``; ``boxes`` empty for "no tip here").

        ConflictError when the frame changed since ``expected_revision``, or when that side's
        reading is no longer ``expected_reading`` (the checksum of the reading the reader saw,
        ``readings.NO_READING`` for none): a reader checks their own side only, since the other
        reader's work is hidden from them.

        The reader must be that annotator of the case (the roster's role). The reading
        supersedes the current one of that side, as a changed file would, and the protocol
        reconciles it as it does files. An import keeps it while the annotator's folder has no
        file for that frame, or only the file it was drawn over; a file new or changed since
        supersedes it (``annotations.store_import``). Returns the new state.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            save_reading_in(connection, case_row, frame, reader, side, boxes, expected_revision, expected_reading)
            return self._frame_state_in(connection, case, frame)

    def withdraw_reading(self, case: str, frame: int, reader: str, side: str,
                         expected_revision: int | None = None, *, expected_reading: str | None = None) -> FrameState:
        """Take back annotator A's or B's reading of a frame that they made in the browser (their undo
        of a first reading): that side has no reading of the frame again. Returns the new state.

        BadInputError for a reading from a file (it lives in the annotator's folder) or none at all.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            withdraw_reading_in(connection, case_row, frame, reader, side, expected_revision, expected_reading)
            return self._frame_state_in(connection, case, frame)

    def decide_batch(self, case: str, reviewer: str, action: str, revisions: Mapping[int, int],
                     reason: str | None = None) -> list[FrameState]:
        """The same decision (one that takes no box) on every frame of ``revisions``, which maps each
        frame to the revision its reviewer saw: all of them or none, in one transaction, as one batch
        that ``undo`` takes back and ``redo`` brings back as a whole. Returns the new states in frame order.

        ConflictError (naming the frames) when any of them changed since; BadInputError when the action
        is impossible on any of them.
        """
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
            states = []
            for frame in frames:
                state, who = decide_in(connection, case_row, frame, reviewer, action, None, reason, None, batch=batch)
                new_state = self._frame_state_in(connection, case, frame)
                write_audit(connection, who, "decide", case, frame, state_record(state),
                            dict(state_record(new_state), action=action, reason=reason, batch=batch))
                states.append(new_state)
        return states

    def refusals(self, case: str, frame: int, reviewer: str, actions: Iterable[str]) -> dict[str, str]:
        """Why each of ``actions`` would be refused on this frame now ({action: reason}, the possible ones left
        out): the same check as ``decide``, nothing written. Box actions are not asked (they need the box)."""
        with self._reading() as connection:
            return refusals_in(connection, self._case_row(connection, case), frame, reviewer, list(actions))

    def history(self, case: str, reviewer: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(frames ``undo`` would take back, frames ``redo`` would bring back) for this reviewer in this case."""
        with self._reading() as connection:
            case_row = self._case_row(connection, case)
            try:
                reviewer = acting_person(connection, reviewer, case).name
            except BadInputError:  # not on the roster: no decisions of theirs
                return (), ()
            return history_in(connection, case_row, reviewer)

    def undo(self, case: str, reviewer: str) -> FrameState | None:
        """Take back the reviewer's latest decision in force in this case (None: nothing to undo); a batch
        (``decide_batch``) is taken back as a whole, and the state of its first frame returned.

        ConflictError when someone else has decided that frame (any frame of the batch) since.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            reviewer = acting_person(connection, reviewer, case).name
            states = undo_in(connection, case_row, reviewer, self._frame_state_in)
        return states[0] if states else None

    def redo(self, case: str, reviewer: str) -> FrameState | None:
        """Bring back the reviewer's most recently undone decision, or batch (None: nothing to redo);
        returns the state of its (first) frame.

        ConflictError when the frame (any frame of the batch) changed since the undo.
        """
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            reviewer = acting_person(connection, reviewer, case).name
            states, conflict = redo_in(connection, case_row, reviewer, self._frame_state_in)
        if conflict is not None:  # raised once the closed redo chain is committed
            raise conflict
        return states[0] if states else None

    def data_version(self) -> int:
        """A number that changes whenever another connection (another process) commits to this workspace."""
        with self._lock:
            return self._connection.execute("PRAGMA data_version").fetchone()[0]

    # --- the roster (annotations.roster) --------------------------------------------
    def reviewers(self) -> list[Reviewer]:
        with self._reading() as connection:
            return roster.reviewers(connection)

    def reviewer(self, name: str) -> Reviewer | None:
        """The roster's reviewer of that name (compared after normalisation), or None."""
        with self._reading() as connection:
            return roster.find_reviewer(connection, name)

    def add_reviewer(self, name: str, roles: Iterable[Role], added_by: str | None = None) -> tuple[Reviewer, str]:
        """Add a reviewer; returns the reviewer and their secret, which is not kept: show it once."""
        with self._transaction() as connection:
            return roster.add_reviewer(connection, name, roles, added_by or default_user())

    def remove_reviewer(self, name: str, removed_by: str | None = None) -> Reviewer:
        with self._transaction() as connection:
            return roster.remove_reviewer(connection, name, removed_by or default_user())

    def replace_secret(self, name: str, by: str | None = None) -> tuple[Reviewer, str]:
        """A new secret for a reviewer (the old one stops working); show it once."""
        with self._transaction() as connection:
            return roster.replace_secret(connection, name, by or default_user())

    def reviewer_by_secret(self, secret: str) -> Reviewer | None:
        """Who signs in with this secret (None: nobody)."""
        with self._reading() as connection:
            return roster.reviewer_by_secret(connection, secret)

    def roles_on(self, name: str, case: str) -> frozenset[str]:
        """The roles the reviewer ``name`` holds on ``case`` (annotator_a / annotator_b of it,
        reviewer, adjudicator); empty for someone not on the roster."""
        reviewer = self.reviewer(name)
        return frozenset() if reviewer is None else reviewer.roles_on(case)

    # --- tracker proposals --------------------------------------------------------
    def store_proposals(self, case: str, model_version: str, proposals: Iterable,
                        expected_case_revision: int | None = None) -> int:
        """Store tracker proposals ``(frame, Box | None, confidence, flags)``; returns how many changed.

        Each replaces the frame's previous proposal; flags (low_confidence, tracker_deviation,
        forward_backward_disagreement, ...) join the frame's flags. Never a label.
        ``expected_case_revision`` is the ``case_revision`` the proposals were tracked from:
        when the case changed since (a re-import, a decision), nothing is stored and
        ConflictError says so.
        """
        if not model_version:
            raise BadInputError("proposals need the tracker's model version", "proposals")
        stored = 0
        with self._transaction() as connection:
            case_row = self._case_row(connection, case)
            if expected_case_revision is not None and case_row["revision"] != expected_case_revision:
                raise ConflictError(
                    f"case {case!r} changed while the tracker ran (revision {expected_case_revision}, now "
                    f"{case_row['revision']}); its proposals were not stored", f"case {case}")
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
                    reading_a=state.reading_a,
                    reading_b=state.reading_b,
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
                a_dir=info.a_dir,
                b_dir=info.b_dir,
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
