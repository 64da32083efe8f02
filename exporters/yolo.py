"""YOLO (Ultralytics) detection export.

Layout::

    OUT/images/<split>/<case>_frame_0000.png
    OUT/labels/<split>/<case>_frame_0000.txt    "0 cx cy w h", normalised to [0, 1]
    OUT/data.yaml                               path, train, val, test, names {0: tip}

The class map is fixed: ``0: tip``. A trusted "no tip visible" frame is an image with an
empty label file (YOLO's negative). YOLO has no place for a status, so unconfirmed
frames without a box are never exported here, and ``--include-unconfirmed`` only adds
unconfirmed boxes (decisions.csv says which). Boxes reaching past the image are clipped
to it, as YOLO's loader drops coordinates outside [0, 1]. ``path`` in data.yaml is the
export folder's absolute path; edit it after moving the folder.
"""

from __future__ import annotations

import yaml

from exporters.common import ABSENT, BOX, CATEGORY_NAME, SPLITS, ExportContext, ExportOptions, ExportResult, iter_frames, run_export

FORMAT = "yolo"
CLASS_ID = 0


def export(cases, out, options: ExportOptions = ExportOptions(), protected=()) -> ExportResult:
    return run_export(cases, out, options, FORMAT, write, protected)


def write(context: ExportContext) -> None:
    for planned in context.cases:
        case = planned.case
        wanted = {}
        for frame in range(case.frames):
            role = context.role(planned, frame)
            box = planned.label(frame).box
            if role == BOX:
                box = box.clipped(case.width, case.height)
                role = BOX if box is not None else None
            if role in (BOX, ABSENT):
                wanted[frame] = (role, box)
        for frame, image in iter_frames(planned, sorted(wanted)):
            role, box = wanted[frame]
            stem = f"{planned.name}_frame_{frame:04d}"
            context.write_png(f"images/{planned.split}/{stem}.png", image)
            line = ""
            if role == BOX:
                cx, cy, width, height = box.as_normalized_cxcywh(case.width, case.height)
                line = f"{CLASS_ID} {cx:.6f} {cy:.6f} {width:.6f} {height:.6f}\n"
            context.write_text(f"labels/{planned.split}/{stem}.txt", line)
            context.record(planned, frame, role)
    for split in SPLITS:  # every split folder exists, so data.yaml never points at nothing
        context.path(f"images/{split}").mkdir(parents=True, exist_ok=True)
        context.path(f"labels/{split}").mkdir(parents=True, exist_ok=True)
    data = {
        "path": str(context.final_path),
        **{split: f"images/{split}" for split in SPLITS},
        "nc": 1,
        "names": {CLASS_ID: CATEGORY_NAME},
    }
    context.write_text("data.yaml", yaml.safe_dump(data, sort_keys=False))


def parse_label_line(line: str, image_width: int, image_height: int):
    """One label line back to (class id, Box): the inverse of what ``write`` writes."""
    from annotations.boxes import Box

    class_id, cx, cy, width, height = line.split()
    return int(class_id), Box.from_normalized_cxcywh(float(cx), float(cy), float(width), float(height), image_width, image_height)
