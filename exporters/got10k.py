"""GOT-10k-style tracking export: one folder per sequence, every frame in order.

Layout (as GOT-10k ships it, and as pytracking's and the tiptrack trainer's loaders read it)::

    OUT/<split>/list.txt                 sequence names of that split, one a line
    OUT/<split>/<case>/00000001.png ...  every frame of the sequence, 1-based names
    OUT/<split>/<case>/groundtruth.txt   "x,y,w,h" per frame (pixel corners, floats)
    OUT/<split>/<case>/absence.label     1 where the target is absent, else 0
    OUT/<split>/<case>/cover.label       8 (fully visible) where a box is given, else 0
    OUT/<split>/<case>/status.label      the frame's tiptrack status (confirmed, ...)
    OUT/<split>/<case>/meta_info.ini     GOT-10k keys, then resolution, pixel spacing, frame time

A tracking sequence needs all its frames, so every frame is written, but only boxes that
pass the selection rule are given. Frames without one follow GOT-10k's convention for a
target without a box: ``0,0,0,0`` (a zero-size box, which GOT-10k loaders treat as
invalid) with ``cover.label`` 0; ``absence.label`` is 1 only for a trusted "no tip
visible" and 0 for a frame that simply has no trusted label, so the two stay apart
(``status.label`` names the reason).
"""

from __future__ import annotations

from pathlib import Path

from exporters.common import BOX, ABSENT, SPLITS, ExportContext, ExportOptions, ExportResult, iter_frames, run_export

FORMAT = "got10k"
FULLY_VISIBLE = 8  # GOT-10k's cover.label scale: 0 (fully occluded) .. 8 (fully visible)
NO_BOX = "0,0,0,0"


def export(cases, out, options: ExportOptions = ExportOptions(), protected=()) -> ExportResult:
    return run_export(cases, out, options, FORMAT, write, protected)


def write(context: ExportContext) -> None:
    names = {split: [] for split in SPLITS}
    for planned in context.cases:
        case = planned.case
        folder = f"{planned.split}/{planned.name}"
        names[planned.split].append(planned.name)
        groundtruth, absence, cover, status = [], [], [], []
        for frame, image in iter_frames(planned, range(case.frames)):
            context.write_png(f"{folder}/{frame + 1:08d}.png", image)
            label = planned.label(frame)
            role = context.role(planned, frame)
            if role == BOX:
                x, y, width, height = label.box.as_xywh()
                groundtruth.append(f"{x:.4f},{y:.4f},{width:.4f},{height:.4f}")
                cover.append(FULLY_VISIBLE)
            else:
                groundtruth.append(NO_BOX)
                cover.append(0)
            absence.append(1 if role == ABSENT else 0)
            status.append(label.status)
            if role in (BOX, ABSENT):
                context.record(planned, frame, role)
        context.write_text(f"{folder}/groundtruth.txt", "".join(f"{line}\n" for line in groundtruth))
        context.write_text(f"{folder}/absence.label", "".join(f"{v}\n" for v in absence))
        context.write_text(f"{folder}/cover.label", "".join(f"{v}\n" for v in cover))
        context.write_text(f"{folder}/status.label", "".join(f"{v}\n" for v in status))
        context.write_text(f"{folder}/meta_info.ini", meta_info(context, planned))
    for split in SPLITS:
        context.write_text(f"{split}/list.txt", "".join(f"{name}\n" for name in names[split]))


def meta_info(context: ExportContext, planned) -> str:
    """GOT-10k's meta_info.ini: loaders read lines 5-9 by position, so the order is kept."""
    case = planned.case
    fps = 1000.0 / case.frame_time_ms if case.frame_time_ms else None
    lines = [
        "[METAINFO]",
        "url: none",
        "begin_frame: 1",
        f"end_frame: {case.frames}",
        f"anno_fps: {fps:.1f}Hz" if fps else "anno_fps: none",
        "object_class: guidewire tip",
        "motion_class: cardiac and respiratory motion",
        "major_class: medical device",
        "root_class: object",
        "motion_adverb: quickly",
        f"resolution: ({case.width}, {case.height})",
        f"frames: {case.frames}",
        f"pixel_spacing_mm: {_value(case.pixel_spacing_mm)}",
        f"spacing_source: {_value(case.spacing_source)}",
        f"frame_time_ms: {_value(case.frame_time_ms)}",
        f"split: {planned.split}",
    ]
    if not context.deid.enabled:
        lines.append(f"source: {case.sequence_path}")
    return "\n".join(lines) + "\n"


def _value(value) -> str:
    return "none" if value is None else str(value)


def read_groundtruth(path):
    """groundtruth.txt back to a list of Box or None (zero-size): the inverse of ``write``."""
    from annotations.boxes import Box

    boxes = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        x, y, width, height = (float(v) for v in line.split(","))
        boxes.append(Box.from_xywh(x, y, width, height) if width > 0 and height > 0 else None)
    return boxes
