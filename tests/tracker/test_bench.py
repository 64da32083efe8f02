"""The benchmark's metrics, readers and reports."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from annotations.boxes import Box
from tracker.baselines.ncc import NCCTracker
from tracker.base import Tracker
from tracker.bench import evaluate, markdown_table, run_bench, summarize, write_reports
from tracker.bench_data import BenchSequence, read_bench_data
from tracking_sequences import blob_sequence


class OffsetTracker(Tracker):
    """Answers the true box shifted by a known offset: metrics must come out exactly."""

    name = "offset"

    def __init__(self, truth: list[Box], offsets: list[float]):
        self.truth, self.offsets, self.index = truth, offsets, 0

    def init(self, frame, box):
        self.index = 0

    def update(self, frame):
        self.index += 1
        return self.truth[self.index].translated(self.offsets[self.index], 0.0), 0.5


def blob_bench_sequence(**kwargs) -> BenchSequence:
    frames, boxes = blob_sequence(frames=10, **kwargs)
    return BenchSequence("blob", frames, tuple(boxes), 0.25)


def test_metrics_of_known_errors():
    sequence = blob_bench_sequence()
    offsets = [0.0, 1.0, 2.0, 3.0, 8.0, 0.0, 0.0, 6.0, 0.0, 1.0]
    result = evaluate(OffsetTracker(list(sequence.boxes), offsets), sequence, "offset")
    summary = summarize([result])
    errors = np.array(offsets[1:])
    assert result.frames == list(range(1, 10))
    assert summary["center_error_px"]["mean"] == pytest.approx(errors.mean())
    assert summary["center_error_px"]["std"] == pytest.approx(errors.std())
    assert summary["center_error_px"]["min"] == 0.0 and summary["center_error_px"]["max"] == 8.0
    assert summary["center_error_mm"]["mean"] == pytest.approx(errors.mean() * 0.25)
    assert summary["failure_rate"] == pytest.approx(2 / 9)  # 8 and 6 px exceed 5 px
    # A 12 px box shifted by d px sideways overlaps (12 - d) / (12 + d).
    assert summary["iou"] == pytest.approx(np.mean((12 - errors) / (12 + errors)))
    assert summary["frames_tracked"] == 9 and summary["fps"] > 0
    assert summary["latency_ms"]["p50"] <= summary["latency_ms"]["p95"]


def test_frames_without_a_true_box_are_tracked_but_not_scored():
    frames, boxes = blob_sequence(frames=10)
    boxes = [None if i in (3, 4) else b for i, b in enumerate(boxes)]
    sequence = BenchSequence("gaps", frames, tuple(boxes), None)
    result = evaluate(NCCTracker(), sequence, "ncc")
    assert result.frames == [1, 2, 5, 6, 7, 8, 9]
    assert result.all_frames == list(range(1, 10))
    assert result.all_errors_px[2] is None and result.all_errors_px[3] is None
    summary = summarize([result])
    assert summary["center_error_mm"]["mean"] is None  # no calibration, no mm
    assert summary["frames_tracked"] == 9 and summary["frames_scored"] == 7


def test_reports_are_written(tmp_path):
    sequence = blob_bench_sequence()
    report = run_bench([sequence], {"ncc": NCCTracker})
    written = write_reports(report, tmp_path)
    saved = json.loads((tmp_path / "bench.json").read_text())
    assert saved["trackers"]["ncc"]["center_error_px"]["mean"] < 0.5
    assert saved["trackers"]["ncc"]["model_version"] == "ncc"
    assert len(saved["trackers"]["ncc"]["curves"]["blob"]["center_error_px"]) == 9
    table = (tmp_path / "bench.md").read_text()
    assert "| ncc |" in table and "mean px" in table and table.count("\n|") >= 2
    assert written["plots"] == [tmp_path / "errors_blob.png"]
    with Image.open(written["plots"][0]) as image:
        assert image.size[0] > 400 and image.size[1] > 200


def test_markdown_shows_na_without_calibration():
    frames, boxes = blob_sequence(frames=5)
    report = run_bench([BenchSequence("raw", frames, tuple(boxes), None)], {"ncc": NCCTracker})
    row = next(line for line in markdown_table(report).splitlines() if line.startswith("| ncc"))
    assert row.count("n/a") == 6  # the four mm columns, and both intervals: one sequence has no spread


def test_intervals_come_from_resampling_sequences():
    sequence = blob_bench_sequence()
    still = evaluate(OffsetTracker(list(sequence.boxes), [0.0] * 10), sequence, "offset")
    off = evaluate(OffsetTracker(list(sequence.boxes), [8.0] * 10), sequence, "offset")
    summary = summarize([still, off])
    assert summary["center_error_px"]["mean"] == pytest.approx(4.0)
    # Two runs of equal length resample to means of 0, 4 or 8 px, failures of 0, 50 or 100 %.
    assert summary["mean_center_error_px_ci95"] == pytest.approx([0.0, 8.0])
    assert summary["failure_rate_ci95"] == pytest.approx([0.0, 1.0])
    report = {"failure_px": 5.0, "sequences": [{"scored": 9}, {"scored": 9}],
              "trackers": {"offset": {**summary, "model_version": "offset"}}}
    row = next(line for line in markdown_table(report).splitlines() if line.startswith("| offset"))
    assert "| 0.00-8.00 |" in row and "| 0.0-100.0% |" in row


def write_got10k(folder, frames, boxes, absent=(), spacing="0.3"):
    folder.mkdir(parents=True)
    for index, frame in enumerate(frames):
        Image.fromarray(frame).save(folder / f"{index + 1:08d}.png")
    lines = []
    for index, box in enumerate(boxes):
        x, y, w, h = box.as_xywh()
        lines.append("0,0,0,0" if index in absent else f"{x},{y},{w},{h}")
    (folder / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    (folder / "absence.label").write_text("".join("1\n" if i in absent else "0\n" for i in range(len(boxes))))
    (folder / "meta_info.ini").write_text(f"[METAINFO]\nurl: none\npixel_spacing_mm: {spacing}\n")


def test_reads_a_got10k_export(tmp_path):
    frames, boxes = blob_sequence(frames=6)
    write_got10k(tmp_path / "val" / "case_a", frames, boxes, absent={2})
    write_got10k(tmp_path / "test" / "case_b", frames, boxes, spacing="none")
    (tmp_path / "val" / "list.txt").write_text("case_a\n")
    sequences = {s.name: s for s in read_bench_data(tmp_path)}
    assert set(sequences) == {"val_case_a", "test_case_b"}
    a = sequences["val_case_a"]
    assert a.pixel_spacing_mm == 0.3 and len(a) == 6
    assert a.boxes[2] is None and a.boxes[0].center == pytest.approx(boxes[0].center)
    np.testing.assert_array_equal(a.frames[3], frames[3])
    assert sequences["test_case_b"].pixel_spacing_mm is None


def test_reads_synthetic_cases(tmp_path):
    writer = pytest.importorskip("annotations.synthetic.writer")
    writer.generate_dataset(tmp_path, cases=1, frames=4, seed=5, size=128)
    (sequence,) = read_bench_data(tmp_path)
    truth = json.loads((tmp_path / "case_000" / "ground_truth.json").read_text())
    assert sequence.name == "case_000" and len(sequence) == 4
    assert sequence.frames.shape == (4, 128, 128) and sequence.frames.dtype == np.uint8
    assert sequence.pixel_spacing_mm == pytest.approx(truth["pixel_spacing_mm"])
    for box, values, visible in zip(sequence.boxes, truth["boxes"], truth["visible"]):
        assert (box is None) == (not visible)
        if box is not None:
            assert box.as_list() == pytest.approx(values)


def test_no_ground_truth_is_bad_input(tmp_path):
    from annotations.errors import BadInputError

    with pytest.raises(BadInputError, match="no sequence with ground truth"):
        read_bench_data(tmp_path)
