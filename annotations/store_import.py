"""Importing a case into the workspace: new cases, and re-imports that keep every decision.

Readings are compared with the current ones field by field (file, checksum, boxes,
flags): an unchanged file adds no row; a changed one supersedes the old reading, bumps
the frame's revision and is written to the audit log, with ``needs_rereview`` when the
decision in force was based on other readings.

Readings drawn in the browser (``Workspace.save_reading``) meet files by one rule: the
newer reading of a side counts. A browser reading stands while the folder has no file for
its frame, and while the file there is the one the store had already read when the reader
drew over it; a file that is new or changed since then supersedes the browser reading
(kept in the history and the audit log, and counted in ``ImportResult.browser_replaced``).
"""

from __future__ import annotations

import json
from typing import Sequence

from annotations.case_files import SequenceFacts
from annotations.errors import BadInputError
from annotations.protocol import Thresholds
from annotations.readings import Problem, Reading
from annotations.store_records import (
    ANNOTATORS,
    ImportResult,
    boxes_json,
    case_thresholds,
    current_decision,
    now,
    reading_basis,
    reading_record,
    write_audit,
)


def import_into(
    connection,
    name: str,
    facts: SequenceFacts,
    readings_a: dict[int, Reading],
    readings_b: dict[int, Reading],
    *,
    a_dir: str,
    b_dir: str,
    problems: Sequence[Problem],
    thresholds: Thresholds | None,
    labels: Sequence[str],
    annotator_a: str,
    annotator_b: str,
    who: str,
) -> ImportResult:
    """Add or update one case inside the caller's transaction (see ``Workspace.import_readings``)."""
    keys = facts.frame_keys or tuple(f"frame_{i:04d}" for i in range(facts.frames))
    if len(keys) != facts.frames:
        raise BadInputError(f"{len(keys)} frame keys for {facts.frames} frames", facts.path)
    problems_json = json.dumps([p.to_dict() for p in problems])
    labels_json = json.dumps(list(labels))
    row = connection.execute("SELECT * FROM cases WHERE name = ?", (name,)).fetchone()
    created = row is None
    case_changed = False
    stamp = now()
    if created:
        used = thresholds or Thresholds()
        cursor = connection.execute(
            "INSERT INTO cases (name, sequence_path, a_dir, b_dir, annotator_a, annotator_b, frames, height, width, "
            "pixel_spacing_mm, spacing_source, frame_time_ms, thresholds, labels, problems, created_at, updated_at) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                name, facts.path, a_dir, b_dir, annotator_a, annotator_b, facts.frames, facts.height, facts.width,
                facts.pixel_spacing_mm, facts.spacing_source, facts.frame_time_ms, json.dumps(used.to_dict()),
                labels_json, problems_json, stamp, stamp,
            ),
        )
        case_id = cursor.lastrowid
        connection.executemany(
            "INSERT INTO frames (case_id, frame, frame_key) VALUES (?, ?, ?)",
            [(case_id, i, keys[i]) for i in range(facts.frames)],
        )
    else:
        case_id = row["id"]
        if row["frames"] != facts.frames or (row["height"], row["width"]) != (facts.height, facts.width):
            raise BadInputError(
                f"case {name!r} has {row['frames']} frames of {row['width']}x{row['height']}, this sequence "
                f"{facts.frames} of {facts.width}x{facts.height}; import it under another name",
                facts.path,
            )
        used = thresholds or case_thresholds(row)
        case_changed = _update_case(connection, row, who, dict(
            sequence_path=facts.path, a_dir=a_dir, b_dir=b_dir, annotator_a=annotator_a, annotator_b=annotator_b,
            pixel_spacing_mm=facts.pixel_spacing_mm, spacing_source=facts.spacing_source,
            frame_time_ms=facts.frame_time_ms, thresholds=json.dumps(used.to_dict()), labels=labels_json,
            problems=problems_json,
        ))
    result = ImportResult(
        case=name, created=created, frames=facts.frames, pixel_spacing_mm=facts.pixel_spacing_mm,
        thresholds=used, problems=list(problems),
    )
    frame_rows = connection.execute(
        "SELECT id, frame, frame_key FROM frames WHERE case_id = ? ORDER BY frame", (case_id,)
    ).fetchall()
    changed_keys = [r["frame"] for r in frame_rows if r["frame_key"] != keys[r["frame"]]]
    if changed_keys:
        # Frame keys carry the SOPInstanceUID: other keys mean another run, and the case's
        # review decisions would end up on another patient's frames.
        first = changed_keys[0]
        stored = next(r["frame_key"] for r in frame_rows if r["frame"] == first)
        raise BadInputError(
            f"case {name!r} was imported from another run (frame {first} is {stored!r}, here {keys[first]!r}); "
            "import it under another name",
            facts.path,
        )
    for frame_row in frame_rows:
        _import_frame(connection, name, frame_row, readings_a, readings_b, who, result, stamp)
    if created or case_changed or result.changed:
        connection.execute("UPDATE cases SET revision = revision + 1 WHERE id = ?", (case_id,))
    if created:
        write_audit(connection, who, "import_case", name, None, None, {
            "sequence_path": facts.path, "a_dir": a_dir, "b_dir": b_dir, "frames": facts.frames,
            "readings": result.readings_added, "thresholds": used.to_dict(),
        })
    elif result.changed:
        write_audit(connection, who, "reimport_case", name, None, None, {
            "readings_added": result.readings_added, "readings_updated": result.readings_updated,
            "readings_removed": result.readings_removed, "needs_rereview": result.needs_rereview,
        })
    return result


def _update_case(connection, row, who: str, values: dict) -> bool:
    """Write the case row's changed values; whether any changed."""
    changed = {key: value for key, value in values.items() if row[key] != value}
    if not changed:
        return False
    assignments = ", ".join(f"{key} = ?" for key in changed)
    connection.execute(f"UPDATE cases SET {assignments}, updated_at = ? WHERE id = ?", (*changed.values(), now(), row["id"]))
    if set(changed) - {"problems"}:
        write_audit(connection, who, "update_case", row["name"], None,
                    {key: row[key] for key in changed if key != "problems"},
                    {key: value for key, value in changed.items() if key != "problems"})
    return True


def _import_frame(connection, case: str, frame_row, readings_a, readings_b, who, result: ImportResult, stamp) -> None:
    frame_id, frame = frame_row["id"], frame_row["frame"]
    before, after = {}, {}
    for source, readings in zip(ANNOTATORS, (readings_a, readings_b)):
        new = readings.get(frame)
        current = connection.execute(
            "SELECT * FROM readings WHERE frame_id = ? AND source = ? AND superseded_at IS NULL", (frame_id, source)
        ).fetchone()
        if new is None and current is not None and current["file"] is None:
            continue  # drawn in the browser (Workspace.save_reading): kept while the folder has no file for it
        if new is not None and _drawn_over(connection, frame_id, source, new):
            continue  # the reader drew over this very file in the browser since: the newer reading stands
        new_record = None if new is None else {
            "file": new.file, "checksum": new.checksum, "boxes": [b.as_list() for b in new.boxes], "flags": list(new.flags),
        }
        old_record = None if current is None else reading_record(current)
        if new_record == old_record:
            continue
        if current is not None:
            connection.execute("UPDATE readings SET superseded_at = ? WHERE id = ?", (stamp, current["id"]))
        if new is not None:
            connection.execute(
                "INSERT INTO readings (frame_id, source, file, checksum, boxes, flags, created_at) VALUES (?, ?, ?, ?, ?, ?, ?)",
                (frame_id, source, new.file, new.checksum, boxes_json(new.boxes), json.dumps(list(new.flags)), stamp),
            )
        if current is not None and current["file"] is None and new is not None:
            result.browser_replaced.append((frame, source))
        if current is None:
            result.readings_added += 1
        elif new is None:
            result.readings_removed += 1
        else:
            result.readings_updated += 1
        before[source], after[source] = old_record, new_record
    if not after:
        return
    connection.execute("UPDATE frames SET revision = revision + 1 WHERE id = ?", (frame_id,))
    if not result.created:
        result.changed_frames.append(frame)
        decision = current_decision(connection, frame_id)
        stale = decision is not None and json.loads(decision["basis"]) != reading_basis(connection, frame_id)
        if stale:
            result.needs_rereview.append(frame)
        write_audit(connection, who, "reading_changed", case, frame, before, dict(after, needs_rereview=stale))


def _drawn_over(connection, frame_id: int, source: str, new: Reading) -> bool:
    """Whether ``new`` is the file the store last read for this side and a reading made in the
    browser came after it (the reader drew over the file, or withdrew what they drew over it)."""
    last_file = connection.execute(
        "SELECT id, file, checksum FROM readings WHERE frame_id = ? AND source = ? AND file IS NOT NULL "
        "ORDER BY id DESC LIMIT 1", (frame_id, source),
    ).fetchone()
    if last_file is None or (last_file["file"], last_file["checksum"]) != (new.file, new.checksum):
        return False
    return connection.execute(
        "SELECT 1 FROM readings WHERE frame_id = ? AND source = ? AND file IS NULL AND id > ? LIMIT 1",
        (frame_id, source, last_file["id"]),
    ).fetchone() is not None
