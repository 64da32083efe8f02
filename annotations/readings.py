"""Records loaded from annotator files (frozen, as labelme's own loader would keep them)."""

from __future__ import annotations

from dataclasses import dataclass

from annotations.boxes import Box


@dataclass(frozen=True)
class Problem:
    """One file that could not be used (or only partly): the job goes on without it."""

    file: str  # relative to the annotator folder's parent, e.g. "annotator_b/frame_0031.json"
    message: str
    frame: int | None = None  # the frame it would have been a reading of, where known

    def to_dict(self) -> dict:
        record = {"file": self.file, "message": self.message}
        if self.frame is not None:
            record["frame"] = self.frame
        return record


@dataclass(frozen=True)
class Reading:
    """What one annotator's file says about one frame."""

    frame: int
    file: str  # relative to the annotator folder's parent
    checksum: str  # sha256 of the file's bytes: a changed file is a changed reading
    boxes: tuple[Box, ...]  # every tip shape in the file, as boxes (points and circles converted)
    flags: tuple[str, ...] = ()  # e.g. "several_tip_boxes", "box_outside_image"

    @property
    def box(self) -> Box | None:
        """The tip box this reading stands for (the first tip shape), or None for 'no tip drawn'."""
        return self.boxes[0] if self.boxes else None


LABELME = "labelme"  # read from an annotator's LabelMe file
BROWSER = "browser"  # drawn by the reader in the review UI (``Workspace.save_reading``)
NO_READING = ""  # ``expected_reading`` of a reader who saw no reading of their side


@dataclass(frozen=True)
class ReadingOrigin:
    """Where one annotator's reading of a frame came from: who read it, and how."""

    reader: str  # the annotator's name: the case's annotator for a file, the signed-in reader for the browser
    origin: str  # LABELME or BROWSER
    file: str | None = None  # a LabelMe file, relative to the annotator folder's parent
    at: str | None = None  # when the store took it (ISO 8601, UTC)
    checksum: str = ""  # the reading's identity: its file's sha256, or the hash of what was drawn

    def to_dict(self, *, with_file: bool = True) -> dict:
        record = {"reader": self.reader, "from": self.origin}
        if with_file and self.file:
            record["file"] = self.file
        return record
