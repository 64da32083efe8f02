"""COCO export with videos (the COCO-VID convention used by mmtracking and TAO).

Layout::

    OUT/images/<case>/frame_0000.png
    OUT/annotations/train.json, val.json, test.json    (one per split, maybe empty)

Each JSON has ``videos`` (one per case, with pixel spacing and frame time), ``images``
with ``video_id`` and ``frame_id`` (the 0-based frame index), ``annotations`` with
``bbox`` ``[x, y, w, h]``, ``area``, ``iscrowd`` 0, ``instance_id`` (one tip per video)
and the label's status and provenance (``status``, ``trusted``, ``source``,
``reviewer``, ``reason``, ``flags``, and ``readings``: who made annotator A's and B's
readings and whether from a LabelMe file or in the browser, also on each image), and the
fixed category map ``{1: "tip"}``.
``file_name`` is relative to ``OUT/images``. An image without annotations whose
``status`` is trusted is a confirmed "no tip visible" frame; with
``--include-unconfirmed`` images of unconfirmed frames without a box are added with
``trusted: false`` so that a loader can tell them from negatives.
"""

from __future__ import annotations

from exporters.common import BOX, CATEGORY_NAME, SPLITS, ExportContext, ExportOptions, ExportResult, run_export
from exporters.manifest import tool_version

FORMAT = "coco"
CATEGORIES = [{"id": 1, "name": CATEGORY_NAME, "supercategory": "guidewire"}]


def export(cases, out, options: ExportOptions = ExportOptions(), protected=()) -> ExportResult:
    return run_export(cases, out, options, FORMAT, write, protected)


def write(context: ExportContext) -> None:
    datasets = {
        split: {
            "info": {"description": f"tiptrack {split} split", "version": tool_version()},
            "licenses": [],
            "categories": CATEGORIES,
            "videos": [],
            "images": [],
            "annotations": [],
        }
        for split in SPLITS
    }
    image_id = annotation_id = 0
    for video_id, planned in enumerate(context.cases, start=1):
        dataset = datasets[planned.split]
        info = context.sequence_info(planned)
        dataset["videos"].append({"id": video_id, **info})
        for frame, image, label, role in context.selected_frames(planned):
            file_name = f"{planned.name}/frame_{frame:04d}.png"
            context.write_png(f"images/{file_name}", image)
            image_id += 1
            attributes = context.label_attributes(planned, label)
            dataset["images"].append({
                "id": image_id,
                "file_name": file_name,
                "width": planned.case.width,
                "height": planned.case.height,
                "video_id": video_id,
                "frame_id": frame,
                "frame_key": context.frame_key(label),
                "status": label.status,
                "trusted": label.trusted,
                "tip_visible": role == BOX,
                "readings": attributes["readings"],  # also on a "no tip" image, which has no annotation
            })
            if role == BOX:
                annotation_id += 1
                x, y, width, height = label.box.as_xywh()
                dataset["annotations"].append({
                    "id": annotation_id,
                    "image_id": image_id,
                    "video_id": video_id,
                    "category_id": 1,
                    "instance_id": video_id,
                    "bbox": [x, y, width, height],
                    "area": label.box.area,
                    "iscrowd": 0,
                    **attributes,
                })
            context.record(planned, frame, role)
    for split, dataset in datasets.items():
        context.write_json(f"annotations/{split}.json", dataset)
