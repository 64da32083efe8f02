"""The reconciled view of a workspace: what every exporter reads.

Built by the store (``annotations.store``) from its cases, readings and decisions;
exporters never look at the store's tables themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from annotations.boxes import Box
from annotations.readings import ReadingOrigin

# Frame states that count as a trusted label (double confirmation or adjudication).
TRUSTED_STATES = frozenset({"confirmed", "confirmed_absent", "adjudicated", "second_reader"})


@dataclass(frozen=True)
class FrameLabel:
    frame: int
    status: str  # confirmed, confirmed_absent, disagreement, single_a, single_b, unlabeled, adjudicated, second_reader
    box: Box | None  # the final label; None for absent or not yet decided
    visible: bool  # False when the label says the tip is not visible
    frame_key: str  # stable key: SOPInstanceUID + frame number, or the file name
    source: str  # where the final label came from: consensus, annotator_a, annotator_b, proposal, reviewer, none
    reviewer: str | None = None
    reason: str | None = None
    flags: tuple[str, ...] = ()
    reading_a: ReadingOrigin | None = None  # who made annotator A's reading, from a LabelMe file or in the browser
    reading_b: ReadingOrigin | None = None

    @property
    def trusted(self) -> bool:
        # A decision whose readings changed under it stays in force for review, but is no
        # label to train on until someone has looked again.
        return self.status in TRUSTED_STATES and "needs_rereview" not in self.flags


@dataclass(frozen=True)
class ReconciledCase:
    name: str
    sequence_path: str  # the source SEQUENCE (never modified)
    frames: int
    height: int
    width: int
    pixel_spacing_mm: float | None
    spacing_source: str | None
    frame_time_ms: float | None
    labels: tuple[FrameLabel, ...]
    thresholds: dict = field(default_factory=dict)
    a_dir: str = ""  # the annotators' source folders (never modified)
    b_dir: str = ""
