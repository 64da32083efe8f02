"""The files every export carries besides its format's own: decisions.csv and manifest.json."""

from __future__ import annotations

import csv
import datetime as _dt
import hashlib
import io
import json
import os
from collections import Counter
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Sequence

from exporters.splits import SPLITS

if TYPE_CHECKING:
    from exporters.common import ExportContext, PlannedCase

# Frame roles in an export (see exporters.common).
BOX = "box"
ABSENT = "absent"
UNCONFIRMED = "unconfirmed"
CATEGORY_NAME = "tip"


def tool_version() -> str:
    """The installed package's version, which exports record (pyproject.toml holds the one version)."""
    try:
        return version("tiptrack")
    except PackageNotFoundError:  # a checkout on the path that was never installed
        return "0+unknown"


DECISION_COLUMNS = (
    "case", "split", "frame", "frame_key", "status", "trusted", "visible", "box",
    "source", "reviewer", "reason", "flags", "exported",
    # The annotator readings behind the label: reader, "labelme" or "browser", and the LabelMe file.
    "reader_a", "reading_a_from", "reading_a_file", "reader_b", "reading_b_from", "reading_b_file",
)


def decisions_csv(context: ExportContext) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(DECISION_COLUMNS)
    for planned in context.cases:
        for frame in range(planned.case.frames):
            label = planned.label(frame)
            attributes = context.label_attributes(planned, label)
            readings = []
            for side in ("a", "b"):
                origin = attributes["readings"][side] or {}
                readings += [origin.get("reader", ""), origin.get("from", ""), origin.get("file", "")]
            writer.writerow([
                planned.name,
                planned.split,
                frame,
                context.frame_key(label),
                label.status,
                int(label.trusted),
                int(label.visible),
                json.dumps(label.box.as_list(4)) if label.box is not None else "",
                label.source,
                attributes["reviewer"] or "",
                attributes["reason"] or "",
                ";".join(attributes["flags"]),
                context.exported.get((planned.name, frame), ""),
                *readings,
            ])
    return buffer.getvalue()


def _thresholds(cases: Sequence[PlannedCase]):
    distinct = {json.dumps(p.case.thresholds, sort_keys=True) for p in cases}
    if len(distinct) == 1:
        return cases[0].case.thresholds
    return {p.name: p.case.thresholds for p in cases}


def reading_counts(context: ExportContext) -> dict:
    """Where the readings behind the exported frames came from: LabelMe files or the browser, in all
    and per case, side and reader (de-identified: readers by pseudonym)."""
    origins: Counter = Counter()
    readers: Counter = Counter()
    for planned in context.cases:
        for frame in range(planned.case.frames):
            if not context.exported.get((planned.name, frame)):
                continue
            label = planned.label(frame)
            for side, found in (("annotator_a", label.reading_a), ("annotator_b", label.reading_b)):
                if found is not None:
                    origins[found.origin] += 1
                    readers[(planned.name, side, context.deid.reviewer(found.reader), found.origin)] += 1
    return {
        "of": "the annotator readings behind the exported frames (decisions.csv has them frame by frame)",
        "from": {"labelme": origins.get("labelme", 0), "browser": origins.get("browser", 0)},
        "readers": [{"case": case, "side": side, "reader": reader, "from": origin, "frames": count}
                    for (case, side, reader, origin), count in sorted(readers.items())],
    }


def build_manifest(context: ExportContext) -> dict:
    status_counts: Counter = Counter()
    per_split = {split: {"cases": 0, "frames": 0, BOX: 0, ABSENT: 0, UNCONFIRMED: 0} for split in SPLITS}
    for planned in context.cases:
        per_split[planned.split]["cases"] += 1
        per_split[planned.split]["frames"] += planned.case.frames
        for frame in range(planned.case.frames):
            status_counts[planned.label(frame).status] += 1
            role = context.exported.get((planned.name, frame))
            if role:
                per_split[planned.split][role] += 1
    exported = Counter(context.exported.values())
    files = {}
    for path in sorted(context.root.rglob("*")):
        if path.is_file() and path.name != "manifest.json":
            files[path.relative_to(context.root).as_posix()] = sha256_file(path)
    return {
        "tool": "tiptrack",
        "version": tool_version(),
        "format": context.format,
        "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "options": {
            "include_unconfirmed": context.options.include_unconfirmed,
            "deidentify": context.options.deidentify,
            "free_text": context.deid.free_text_policy,
            "split_fractions": list(context.options.split_fractions),
            "seed": context.options.seed,
        },
        "categories": {"0" if context.format == "yolo" else "1": CATEGORY_NAME},
        "thresholds": _thresholds(context.cases),
        "status_counts": dict(sorted(status_counts.items())),
        "exported": {BOX: exported.get(BOX, 0), ABSENT: exported.get(ABSENT, 0), UNCONFIRMED: exported.get(UNCONFIRMED, 0)},
        "splits": per_split,
        "readings": reading_counts(context),
        "cases": [context.sequence_info(p) for p in context.cases],
        "files": files,
    }


def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
