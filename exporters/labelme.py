"""LabelMe export: one JSON per frame beside a PNG of the frame, as labelme saves them.

Layout::

    OUT/<case>/frame_0000.png
    OUT/<case>/frame_0000.json     rectangle shape "tip" (labelme's own writer)
    OUT/splits.json, decisions.csv, manifest.json

A frame whose trusted label says "no tip visible" gets a file with no shape and the
flag ``tip_not_visible``. With ``--include-unconfirmed`` the other frames are added;
their flag ``unconfirmed`` is set and the status sits in the file's ``tiptrack`` key
(labelme keeps unknown top-level keys as ``other_data``), with the label's provenance:
who decided it, and ``readings``, who made annotator A's and B's readings and whether from
a LabelMe file or in the browser. Frames left out by the selection rule get neither a JSON
nor a PNG.
"""

from __future__ import annotations

from annotations.labelme_io import label_file_class, rectangle_shape
from exporters.common import ABSENT, BOX, CATEGORY_NAME, ExportContext, ExportOptions, ExportResult, run_export

FORMAT = "labelme"


def export(cases, out, options: ExportOptions = ExportOptions(), protected=()) -> ExportResult:
    return run_export(cases, out, options, FORMAT, write, protected)


def write(context: ExportContext) -> None:
    LabelFile = label_file_class()

    for planned in context.cases:
        for frame, image, label, role in context.selected_frames(planned):
            stem = f"{planned.name}/frame_{frame:04d}"
            context.write_png(f"{stem}.png", image)
            shapes = []
            if role == BOX:
                shape = rectangle_shape(label.box, CATEGORY_NAME)
                shape["description"] = label.status
                shapes.append(shape)
            LabelFile().save(
                str(context.path(f"{stem}.json")),
                shapes,
                f"frame_{frame:04d}.png",
                planned.case.height,
                planned.case.width,
                None,
                {"tiptrack": {
                    "case": planned.name,
                    "frame": frame,
                    "frame_key": context.frame_key(label),
                    **context.label_attributes(planned, label),
                }},
                {"tip_not_visible": role == ABSENT, "unconfirmed": not label.trusted},
            )
            context.record(planned, frame, role)
