"""Where a network's own track is captured: the look-alikes that matter are the ones it takes.

The init network of a fine-tune tracks each training sequence from its first labelled frame, as the
runtime would, and every labelled frame where its answer lies more than ``min_px`` from the tip is
kept, with where the track stood. ``train.captured_fraction`` of the pairs then centre their search
crop there, the tip labelled where it lies in the crop: the pair the tracker got wrong, made a
lesson. The correlation peaks of ``distractor_fraction`` are a guess at such places; on the runs the
shipped network loses, the init patch's correlation ranks the tip below the look-alike the track took
(0.44 against 0.63, tracker/weights/HISTORY.md), so the guess misses the ones that count.
"""

from __future__ import annotations

import dataclasses

from tracker.training.data import TrackingSequence


def mine_captures(sequences: list[TrackingSequence], weights: str, min_px: float = 5.0) -> list[TrackingSequence]:
    """``sequences`` with ``captures`` set, tracked by the runtime tracker with ``weights`` and its
    default search (``track_range``); deterministic on one thread."""
    from tracker.runtime import SiameseTracker

    tracker = SiameseTracker(weights=weights, num_threads=1)
    mined = []
    for sequence in sequences:
        labelled = sequence.labelled()
        captures: list[tuple[float, float] | None] = [None] * len(sequence)
        if len(labelled) >= 2:
            start = labelled[0]
            for index, box, _ in tracker.track_range(sequence.frames, start, sequence.boxes[start], len(sequence) - 1):
                truth = sequence.boxes[index]
                if truth is not None and box.center_distance(truth) > min_px:
                    captures[index] = box.center
        mined.append(dataclasses.replace(sequence, captures=tuple(captures)))
    return mined
