"""Run one tracker over frames already in memory, timing each update.

Shared by ``tiptrack track``, the benchmark and the proposal propagation, so that
all of them measure the same thing: the time of ``update`` alone, frames decoded
beforehand.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from annotations.boxes import Box
from tracker.base import TemplateMemory, Tracker


@dataclass(frozen=True)
class TrackedFrame:
    frame: int  # index in the sequence
    box: Box
    confidence: float
    latency_ms: float


@dataclass(frozen=True)
class TrackRun:
    frames: list[TrackedFrame]
    loop_seconds: float  # the whole tracking loop, init excluded

    @property
    def fps(self) -> float:
        return len(self.frames) / self.loop_seconds if self.loop_seconds > 0 else 0.0


def track_frames(tracker: Tracker, frames: Sequence[np.ndarray], box: Box,
                 indices: Sequence[int] | None = None,
                 memory: Sequence[tuple[np.ndarray, Box]] = ()) -> TrackRun:
    """Init on ``frames[0]`` with ``box``, then update on every later frame in order.

    ``indices`` are the sequence's frame numbers of ``frames`` (default 0, 1, ...);
    the result has one entry per frame after the first. ``memory``: other views of the
    target (frame, box), given to a tracker that keeps a template memory.
    """
    indices = list(range(len(frames))) if indices is None else list(indices)
    if len(indices) != len(frames):
        raise ValueError("indices and frames differ in length")
    tracker.init(frames[0], box)
    if isinstance(tracker, TemplateMemory):
        for frame, remembered in memory:
            tracker.remember(frame, remembered)
    tracked = []
    loop_start = time.perf_counter()
    for index, frame in zip(indices[1:], frames[1:]):
        start = time.perf_counter()
        new_box, confidence = tracker.update(frame)
        latency_ms = (time.perf_counter() - start) * 1000.0
        tracked.append(TrackedFrame(index, new_box, float(np.clip(confidence, 0.0, 1.0)), latency_ms))
    return TrackRun(tracked, time.perf_counter() - loop_start)
