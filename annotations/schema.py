"""The workspace's SQLite schema and its migrations.

``PRAGMA user_version`` holds the number of migrations applied; opening a workspace
applies the missing ones in order, each in its own transaction. A workspace written by
a newer tiptrack (more migrations than this one knows) is refused rather than guessed at.

Durability: WAL journal with ``synchronous=FULL``, so a transaction is on disk when
COMMIT returns and survives a killed process and a power cut alike (WAL with NORMAL
would survive a killed process but may lose the last commits on power loss).
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from annotations.errors import BadInputError

DATABASE_NAME = "tiptrack.sqlite"

_V1 = """
CREATE TABLE cases (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    sequence_path TEXT NOT NULL,
    a_dir TEXT NOT NULL,
    b_dir TEXT NOT NULL,
    annotator_a TEXT NOT NULL,
    annotator_b TEXT NOT NULL,
    frames INTEGER NOT NULL CHECK (frames >= 0),
    height INTEGER NOT NULL,
    width INTEGER NOT NULL,
    pixel_spacing_mm REAL,
    spacing_source TEXT,
    frame_time_ms REAL,
    thresholds TEXT NOT NULL,          -- JSON of protocol.Thresholds
    labels TEXT NOT NULL,              -- JSON list of LabelMe labels read as tips
    problems TEXT NOT NULL DEFAULT '[]',
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);

CREATE TABLE frames (
    id INTEGER PRIMARY KEY,
    case_id INTEGER NOT NULL REFERENCES cases(id),
    frame INTEGER NOT NULL,
    frame_key TEXT NOT NULL,
    revision INTEGER NOT NULL DEFAULT 0,  -- bumped by every change a reviewer would see
    UNIQUE (case_id, frame)
);

-- Every reading ever seen; a changed one is superseded, never overwritten.
CREATE TABLE readings (
    id INTEGER PRIMARY KEY,
    frame_id INTEGER NOT NULL REFERENCES frames(id),
    source TEXT NOT NULL CHECK (source IN ('annotator_a', 'annotator_b', 'tracker', 'reviewer')),
    file TEXT,                 -- annotators: relative to the annotator folder's parent
    checksum TEXT,             -- annotators: sha256 of the file
    boxes TEXT NOT NULL,       -- JSON list of [x1, y1, x2, y2]
    flags TEXT NOT NULL DEFAULT '[]',
    model_version TEXT,        -- tracker
    confidence REAL,           -- tracker
    reviewer TEXT,             -- reviewer
    created_at TEXT NOT NULL,
    superseded_at TEXT         -- NULL while current
);
CREATE INDEX readings_by_frame ON readings (frame_id, source, superseded_at);

CREATE TABLE decisions (
    id INTEGER PRIMARY KEY,
    frame_id INTEGER NOT NULL REFERENCES frames(id),
    reviewer TEXT NOT NULL,
    action TEXT NOT NULL,
    status TEXT NOT NULL,      -- adjudicated or second_reader
    box TEXT,                  -- JSON [x1, y1, x2, y2] or NULL
    visible INTEGER NOT NULL,
    source TEXT NOT NULL,      -- consensus, annotator_a, annotator_b, proposal, reviewer
    reason TEXT,
    reading_id INTEGER REFERENCES readings(id),  -- the proposal accepted or the box drawn
    basis TEXT NOT NULL,       -- JSON checksums of the annotator readings the reviewer saw
    created_at TEXT NOT NULL,
    undone_at TEXT,            -- NULL while in force
    undo_seq INTEGER,          -- order of undos, for redo
    undo_revision INTEGER,     -- frame revision right after the undo
    redo_closed INTEGER NOT NULL DEFAULT 0  -- a later decision by the same reviewer ends redo
);
CREATE INDEX decisions_by_frame ON decisions (frame_id, undone_at);
CREATE INDEX decisions_by_reviewer ON decisions (reviewer, undone_at);

CREATE TABLE audit_log (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    who TEXT NOT NULL,
    action TEXT NOT NULL,
    case_name TEXT,
    frame INTEGER,
    before TEXT,               -- JSON
    after TEXT                 -- JSON
);
CREATE INDEX audit_by_case ON audit_log (case_name, id);

CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only'); END;
CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit_log is append-only'); END;
"""

# The roster (annotations.roster): who may act in this workspace, in which roles. A secret
# is never stored, only its SHA-256 (secrets are 192 random bits: no hash can be reversed
# by guessing). Roles: reviewer and adjudicator for the whole workspace (case_name ''),
# annotator_a and annotator_b for one case each.
# cases.revision counts the changes to what a case's labels are made from (readings,
# thresholds, decisions); tracker proposals do not count, so that ``propose`` can tell
# whether the labels it tracked from are still those in force.
_V2 = """
CREATE TABLE reviewers (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    name_key TEXT NOT NULL UNIQUE,     -- annotations.names.name_key(name)
    secret_sha256 TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL
);

CREATE TABLE reviewer_roles (
    reviewer_id INTEGER NOT NULL REFERENCES reviewers(id) ON DELETE CASCADE,
    role TEXT NOT NULL CHECK (role IN ('annotator_a', 'annotator_b', 'reviewer', 'adjudicator')),
    case_name TEXT NOT NULL DEFAULT '',
    UNIQUE (reviewer_id, role, case_name)
);

ALTER TABLE cases ADD COLUMN revision INTEGER NOT NULL DEFAULT 0;
"""

# Decisions taken together (one reviewer's "accept these proposals") share a batch number (NULL:
# a decision of its own). Undo and redo take a batch back and bring it back as one.
_V3 = """
ALTER TABLE decisions ADD COLUMN batch INTEGER;
"""

# One entry per schema version; never edit a released entry, append a new one.
MIGRATIONS: tuple[str, ...] = (_V1, _V2, _V3)
SCHEMA_VERSION = len(MIGRATIONS)


def connect(path: Path) -> sqlite3.Connection:
    """A connection in autocommit mode (transactions are explicit), WAL, foreign keys on."""
    connection = sqlite3.connect(path, timeout=30.0, isolation_level=None, check_same_thread=False)
    try:
        connection.row_factory = sqlite3.Row
        connection.execute("PRAGMA journal_mode=WAL")  # the first read: fails on a file that is not a database
        connection.execute("PRAGMA synchronous=FULL")
        connection.execute("PRAGMA foreign_keys=ON")
        connection.execute("PRAGMA busy_timeout=30000")
    except BaseException:
        connection.close()
        raise
    return connection


def migrate(connection: sqlite3.Connection, where: Path) -> int:
    """Apply the missing migrations; returns the schema version."""
    version = connection.execute("PRAGMA user_version").fetchone()[0]
    if version > SCHEMA_VERSION:
        raise BadInputError(
            f"workspace has schema version {version}, this tiptrack knows up to {SCHEMA_VERSION}; upgrade tiptrack",
            where,
        )
    for number in range(version, SCHEMA_VERSION):
        connection.execute("BEGIN IMMEDIATE")
        try:
            # Another process may have migrated while we waited for the lock.
            if connection.execute("PRAGMA user_version").fetchone()[0] > number:
                connection.execute("COMMIT")
                continue
            for statement in _statements(MIGRATIONS[number]):
                connection.execute(statement)
            connection.execute(f"PRAGMA user_version={number + 1}")
            connection.execute("COMMIT")
        except BaseException:
            connection.execute("ROLLBACK")
            raise
    return SCHEMA_VERSION


def _statements(script: str) -> list[str]:
    """Split a migration script into statements (triggers keep their inner semicolons)."""
    statements, current = [], ""
    for line in script.splitlines(keepends=True):
        stripped = line.split("--", 1)[0]
        current += stripped
        if sqlite3.complete_statement(current):
            if current.strip():
                statements.append(current.strip())
            current = ""
    if current.strip():
        statements.append(current.strip())
    return statements
