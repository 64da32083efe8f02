"""Exports of the reconciled view of a workspace, one module per format.

``export(cases, out, "coco", ExportOptions(...))`` writes a finished export folder;
see ``exporters.common`` for what every format shares (selection rule, splits,
manifest, decisions.csv, the atomic folder) and each module for its layout.
"""

from __future__ import annotations

import importlib

from annotations.errors import BadInputError
from exporters.common import ExportOptions, ExportResult

FORMATS = {
    "labelme": "exporters.labelme",
    "coco": "exporters.coco",
    "yolo": "exporters.yolo",
    "got10k": "exporters.got10k",
}

__all__ = ["FORMATS", "ExportOptions", "ExportResult", "export"]


def export(cases, out, format_name: str, options: ExportOptions = ExportOptions(), protected=()) -> ExportResult:
    """Export ``cases`` to the folder ``out``; ``protected`` names (what, path) pairs besides the
    cases' sources that ``out`` must not be, contain or lie inside (the workspace folder)."""
    if format_name not in FORMATS:
        raise BadInputError(f"unknown export format {format_name!r}; choose one of {', '.join(FORMATS)}", "--format")
    return importlib.import_module(FORMATS[format_name]).export(cases, out, options, protected)
