"""The shipped tracker on the real runs of ../shared/real-xa, against the by-eye labels of
tests/data/real_xa: initialised on each target's first visible frame (its labelled box) and run
to the end, scored on the frames where the end can be seen. The figures of every shipped release
are in docs/tracker.md. Skips where the samples are absent."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from annotations.labelme_io import read_annotator_folder
from annotations.sequence import open_sequence
from tracker.loop import track_frames
from tracker.models.weights import DEFAULT_WEIGHTS
from tracker.runtime import SiameseTracker

pytestmark = pytest.mark.skipif(not DEFAULT_WEIGHTS.is_file(), reason="no shipped weights")

LABELS = Path(__file__).resolve().parents[1] / "data" / "real_xa"
TARGETS = {t["name"]: t for t in json.loads((LABELS / "targets.json").read_text(encoding="utf-8"))["targets"]}
WITHIN_PX = 4.0  # the issue's bar for a real run: the 12 px box's third, about the labels' precision
# Targets the shipped network follows on every visible frame (the bar for the others is below).
FOLLOWED = {"rubo_balloon_distal_end", "gdcm_device_catheter_end", "p1_guiding_catheter_end"}


def track_errors(real_xa_dir: Path, name: str) -> list[float]:
    target = TARGETS[name]
    readings = read_annotator_folder(LABELS / name, frames=target["frames"], height=target["height"],
                                     width=target["width"]).readings
    truth = [readings[f].box if f in target["visible"] else None for f in range(target["frames"])]
    start = min(target["visible"])
    with open_sequence(real_xa_dir / target["source"]) as sequence:
        frames = [sequence.frame(index) for index in range(start, len(sequence))]
    run = track_frames(SiameseTracker(num_threads=1), frames, truth[start], list(range(start, target["frames"])))
    return [math.dist(item.box.center, truth[item.frame].center) for item in run.frames
            if truth[item.frame] is not None and item.box is not None]


@pytest.mark.parametrize("name", sorted(FOLLOWED))
def test_follows_a_device_end_on_every_visible_frame_of_a_real_run(real_xa_dir, name):
    errors = track_errors(real_xa_dir, name)
    assert errors and max(errors) <= WITHIN_PX, [round(e, 1) for e in errors]


@pytest.mark.parametrize("name", sorted(set(TARGETS) - FOLLOWED))
@pytest.mark.xfail(strict=True, reason="the shipped network does not hold this end on every frame (docs/tracker.md)")
def test_real_runs_the_shipped_network_does_not_follow_yet(real_xa_dir, name):
    errors = track_errors(real_xa_dir, name)
    assert errors and max(errors) <= WITHIN_PX, [round(e, 1) for e in errors]
