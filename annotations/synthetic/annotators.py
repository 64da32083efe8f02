"""Two simulated cardiologists reading a synthetic run.

Each reader draws a box per frame around the target (the device end the case names: a
coil tip, a catheter end, a marker band) with a small personal bias and ~1 px jitter.
Now and then a reader skips a frame (more often where the target is hard to see), and
now and then makes a gross error: the box lands on the target's closest look-alike (the
catheter end, the proximal marker, the wire tip), far off along the device, or at a
wrong size. Every departure from a plain
jittered reading is recorded as an event, so tests and the reconciliation can be checked
against what really happened.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from annotations.boxes import Box
from annotations.synthetic.generator import SyntheticCase

ANNOTATORS = ("a", "b")
MISSED_REPRESENTATIONS = ("no_file", "no_tip_shape")


@dataclass(frozen=True)
class AnnotatorEvent:
    frame: int
    annotator: str
    kind: str  # "missed" or "gross_error"
    details: dict

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class AnnotatorReadings:
    annotator: str
    boxes: dict[int, Box]  # frames with a tip box; a missed frame is absent
    missed: dict[int, str]  # frame -> how the miss appears on disk (see MISSED_REPRESENTATIONS)


def _clip(box: Box, size: int) -> Box:
    # Readers cannot draw outside the image; the centre is always inside, so this never empties.
    return box.clipped(size, size) or box


def _gross_error(rng: np.random.Generator, case: SyntheticCase, frame: int, truth: Box) -> tuple[Box, dict]:
    size = case.size
    cx, cy = truth.center
    kind = str(rng.choice(["wrong_structure", "far_off", "wrong_size"]))
    if kind == "wrong_structure" and case.distractors is not None:
        # The target's closest look-alike is also a dark blob; a tired reader can box it.
        dx, dy = (float(v) for v in case.distractors[frame])
        if np.hypot(dx - cx, dy - cy) < 25:
            kind = "far_off"
        else:
            box = Box.from_center(dx, dy, truth.width, truth.height)
    if kind == "far_off":
        distance = rng.uniform(25, 60) * size / 512
        angle = rng.uniform(0, 2 * np.pi)
        box = Box.from_center(float(np.clip(cx + distance * np.cos(angle), 8, size - 8)),
                              float(np.clip(cy + distance * np.sin(angle), 8, size - 8)), truth.width, truth.height)
    elif kind == "wrong_size":
        factor = float(rng.choice([rng.uniform(2.2, 3.5), rng.uniform(0.3, 0.45)]))
        box = Box.from_center(cx, cy, truth.width * factor, truth.height * factor)
    elif kind == "wrong_structure" and case.distractors is None:
        box = Box.from_center(size - cx, size - cy, truth.width, truth.height)
    box = _clip(box, size)
    return box, {"error": kind, "box": box.as_list(2), "truth": truth.as_list(2),
                 "center_distance_px": round(box.center_distance(truth), 2)}


def simulate_annotators(case: SyntheticCase, seed: int, miss_rate: float = 0.025,
                        gross_rate: float = 0.025, jitter_px: float = 0.7,
                        ) -> tuple[dict[str, AnnotatorReadings], list[AnnotatorEvent]]:
    streams = np.random.SeedSequence([int(seed), 0xA770]).spawn(len(ANNOTATORS))
    readings: dict[str, AnnotatorReadings] = {}
    events: list[AnnotatorEvent] = []
    for name, stream in zip(ANNOTATORS, streams):
        rng = np.random.default_rng(stream)
        bias = rng.normal(0.0, 0.4, size=2)  # where this reader habitually centres the tip
        size_habit = rng.uniform(-1.0, 1.0)  # and how large they draw it
        boxes: dict[int, Box] = {}
        missed: dict[int, str] = {}
        for frame, truth in enumerate(case.boxes):
            hard = not case.visible[frame]
            if rng.uniform() < (miss_rate * (6.0 if hard else 1.0)):
                missed[frame] = str(rng.choice(MISSED_REPRESENTATIONS))
                events.append(AnnotatorEvent(frame, name, "missed", {
                    "representation": missed[frame], "tip_visible": not hard}))
                continue
            if rng.uniform() < gross_rate:
                box, details = _gross_error(rng, case, frame, truth)
                boxes[frame] = box
                events.append(AnnotatorEvent(frame, name, "gross_error", details))
                continue
            spread = jitter_px * (2.0 if hard else 1.0)
            cx, cy = truth.center
            cx += bias[0] + rng.normal(0, spread)
            cy += bias[1] + rng.normal(0, spread)
            width = max(4.0, truth.width + size_habit + rng.normal(0, 0.5))
            height = max(4.0, truth.height + size_habit + rng.normal(0, 0.5))
            boxes[frame] = _clip(Box.from_center(cx, cy, width, height), case.size)
        readings[name] = AnnotatorReadings(name, boxes, missed)
    events.sort(key=lambda event: (event.frame, event.annotator))
    return readings, events
