"""Records the workspace store hands out, and the small row helpers its modules share."""

from __future__ import annotations

import functools
import getpass
import json
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Iterable

from annotations.boxes import Box
from annotations.case_files import problem_frame_flags
from annotations.protocol import FLAG_NEEDS_REREVIEW, Proposal, Thresholds
from annotations.readings import Problem, ReadingOrigin

ANNOTATORS = ("annotator_a", "annotator_b")


# --- records handed out -------------------------------------------------------------
@dataclass(frozen=True)
class CaseInfo:
    name: str
    sequence_path: str
    a_dir: str
    b_dir: str
    annotator_a: str
    annotator_b: str
    frames: int
    height: int
    width: int
    pixel_spacing_mm: float | None
    spacing_source: str | None
    frame_time_ms: float | None
    thresholds: Thresholds
    labels: tuple[str, ...]
    problems: tuple[Problem, ...]


@dataclass(frozen=True)
class FrameState:
    """Everything a reviewer sees of one frame, at one revision."""

    frame: int
    status: str  # protocol state, or adjudicated / second_reader once reviewed
    box: Box | None  # the final label (None: absent, or not decided yet)
    a: Box | None
    b: Box | None
    consensus: Box | None  # mean of A and B whenever both drew a box
    proposal: Proposal | None
    flags: tuple[str, ...]
    severity: float
    revision: int
    decided_by: str | None
    reason: str | None
    frame_key: str
    visible: bool  # False when the label says "no tip visible"
    source: str  # where the final label came from: consensus, annotator_a/b, proposal, reviewer, none
    protocol_status: str  # the state before review
    action: str | None = None  # the decision in force, if any
    decision_id: int | None = None
    center_distance_px: float | None = None
    center_distance_mm: float | None = None
    iou: float | None = None
    reading_a: ReadingOrigin | None = None  # who made reading A and how (None: no reading A)
    reading_b: ReadingOrigin | None = None

    @property
    def needs_rereview(self) -> bool:
        return FLAG_NEEDS_REREVIEW in self.flags


@dataclass(frozen=True)
class AuditEntry:
    id: int
    at: str
    who: str
    action: str
    case: str | None
    frame: int | None
    before: object
    after: object


@dataclass
class ImportResult:
    case: str
    created: bool
    frames: int
    pixel_spacing_mm: float | None
    thresholds: Thresholds
    readings_added: int = 0
    readings_updated: int = 0
    readings_removed: int = 0
    changed_frames: list[int] = field(default_factory=list)
    needs_rereview: list[int] = field(default_factory=list)  # frames whose decision saw other readings
    browser_replaced: list[tuple[int, str]] = field(default_factory=list)  # (frame, side): a new file replaced a browser reading
    summary: dict[str, int] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)

    @property
    def changed(self) -> bool:
        return self.created or bool(self.readings_added or self.readings_updated or self.readings_removed)


# --- helpers ------------------------------------------------------------------------
def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def box_json(box: Box | None) -> str | None:
    return None if box is None else json.dumps(box.as_list())


def box_from_json(text: str | None) -> Box | None:
    return None if text is None else Box.from_list(json.loads(text))


def boxes_json(boxes: Iterable[Box]) -> str:
    return json.dumps([box.as_list() for box in boxes])


def case_thresholds(case_row) -> Thresholds:
    """The thresholds a case row keeps as JSON."""
    return Thresholds.from_options(json.loads(case_row["thresholds"]))


def default_user() -> str:
    try:
        return getpass.getuser()
    except Exception:  # no login name in some containers
        return "unknown"


@functools.lru_cache(maxsize=64)
def problem_flags(problems_json: str, frames: int) -> dict[int, tuple[str, ...]]:
    return problem_frame_flags([Problem(**item) for item in json.loads(problems_json)], frames)


def reading_record(row) -> dict:
    return {"file": row["file"], "checksum": row["checksum"], "boxes": json.loads(row["boxes"]), "flags": json.loads(row["flags"])}


def write_audit(connection, who: str, action: str, case: str | None, frame: int | None, before=None, after=None) -> None:
    """Append one entry to the audit log (inside the caller's transaction)."""
    connection.execute(
        "INSERT INTO audit_log (at, who, action, case_name, frame, before, after) VALUES (?, ?, ?, ?, ?, ?, ?)",
        (
            now(),
            who,
            action,
            case,
            frame,
            None if before is None else json.dumps(before, sort_keys=True),
            None if after is None else json.dumps(after, sort_keys=True),
        ),
    )


def current_decision(connection, frame_id: int):
    """The decision in force on a frame (the latest not undone), or None."""
    return connection.execute(
        "SELECT * FROM decisions WHERE frame_id = ? AND undone_at IS NULL ORDER BY id DESC LIMIT 1", (frame_id,)
    ).fetchone()


def basis_of(readings) -> dict:
    """Checksums of the current annotator readings ({source: row}): what a decision is based on."""
    return {source: None if readings.get(source) is None else readings[source]["checksum"] for source in ANNOTATORS}


def reading_basis(connection, frame_id: int) -> dict:
    """``basis_of`` the frame's current annotator readings, read from the database."""
    rows = connection.execute(
        "SELECT source, checksum FROM readings WHERE frame_id = ? AND source IN ('annotator_a', 'annotator_b') "
        "AND superseded_at IS NULL",
        (frame_id,),
    )
    return basis_of({row["source"]: row for row in rows})
