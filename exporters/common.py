"""What every export format shares: the atomic export folder, the selection rule, and
the plan of cases (names, patient-level splits from ``exporters.splits``); the driver
adds splits.json and, from ``exporters.manifest``, decisions.csv and manifest.json.

Selection rule (the same for every format):

- A frame whose label is *trusted* (double-confirmed, adjudicated, or confirmed by a
  second reader; ``FrameLabel.trusted``) is exported as a label: a ``box`` when the tip
  is visible, else ``absent`` (a trusted "no tip in this frame").
- Any other frame is left out of the label files. With ``include_unconfirmed`` it is
  added with its status: as a ``box`` when it has one, else as ``unconfirmed`` (an image
  with its status but no box). Formats with no place for a status (YOLO) leave the
  ``unconfirmed`` frames out even then, because an image without boxes would read as
  "no tip here". GOT-10k keeps every frame of a sequence (trackers need them in order)
  and marks the ones without a trusted box, see ``exporters.got10k``.

Export folder: everything is written into a hidden sibling folder
``.OUT.partial-XXXX`` and renamed to ``OUT`` only when complete, so ``OUT`` is either
the whole export or absent. An existing, non-empty ``OUT`` is refused unless
``overwrite`` is set and it holds an earlier tiptrack export and nothing else
(``exporters.destination``); then the old folder is replaced only after the new one is
complete. ``OUT`` must not be, contain or lie inside the workspace or a case's sources.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Sequence

import numpy as np

from annotations.atomic import write_json_atomic
from annotations.errors import BadInputError, TiptrackError
from annotations.reconciled import FrameLabel, ReconciledCase
from exporters.deidentify import Deidentifier, find_leaks, identifying_values
from exporters.destination import check_destination, check_replaceable
from exporters.manifest import ABSENT, BOX, CATEGORY_NAME, UNCONFIRMED, build_manifest, decisions_csv
from exporters.splits import SPLITS, assign_splits, parse_split_argument

__all__ = ["ABSENT", "BOX", "CATEGORY_NAME", "SPLITS", "UNCONFIRMED", "ExportContext", "ExportOptions", "ExportResult",
           "PlannedCase", "assign_splits", "frame_role", "iter_frames", "parse_split_argument", "run_export", "write_png"]


@dataclass(frozen=True)
class ExportOptions:
    include_unconfirmed: bool = False
    deidentify: bool = False
    split_fractions: tuple[float, float, float] = (0.7, 0.15, 0.15)
    seed: int = 0
    overwrite: bool = False
    pseudonym_key: str | None = None  # same key -> same pseudonyms; never written out
    keep_free_text: bool = False  # de-identified: scrub reasons instead of dropping them

    def __post_init__(self) -> None:
        fractions = tuple(float(f) for f in self.split_fractions)
        if len(fractions) != 3 or not all(0 <= f <= 1 for f in fractions) or abs(sum(fractions) - 1.0) > 1e-6:
            raise BadInputError(
                f"split fractions must be three non-negative numbers that sum to 1, got {list(self.split_fractions)}",
                "--split",
            )
        object.__setattr__(self, "split_fractions", fractions)


def frame_role(label: FrameLabel, include_unconfirmed: bool) -> str | None:
    """How the selection rule exports ``label``: BOX, ABSENT, UNCONFIRMED or None (left out)."""
    if label.trusted:
        return BOX if (label.box is not None and label.visible) else ABSENT
    if not include_unconfirmed:
        return None
    return BOX if (label.box is not None and label.visible) else UNCONFIRMED


# --- the plan: cases as they will appear in the export ----------------------------
@dataclass
class PlannedCase:
    case: ReconciledCase
    name: str  # as written in the export (a pseudonym when de-identified)
    split: str
    identifying: frozenset[str]  # identifying values of its header (for scrubbing)
    labels: dict[int, FrameLabel]

    def label(self, frame: int) -> FrameLabel:
        found = self.labels.get(frame)
        if found is not None:
            return found
        return FrameLabel(frame=frame, status="unlabeled", box=None, visible=False, frame_key=f"frame:{frame}", source="none")


@dataclass
class ExportContext:
    """Handed to a format writer: where to write, which cases, and the bookkeeping."""

    root: Path  # the temporary folder being filled
    final_path: Path  # where it will appear
    format: str
    options: ExportOptions
    cases: list[PlannedCase]
    deid: Deidentifier
    exported: dict[tuple[str, int], str] = field(default_factory=dict)  # (case, frame) -> role written

    def role(self, planned: PlannedCase, frame: int) -> str | None:
        return frame_role(planned.label(frame), self.options.include_unconfirmed)

    def record(self, planned: PlannedCase, frame: int, role: str) -> None:
        self.exported[(planned.name, frame)] = role

    def selected_frames(self, planned: PlannedCase) -> Iterator[tuple[int, np.ndarray, FrameLabel, str]]:
        """(frame, display image, label, role) of every frame the selection rule exports, in frame order."""
        roles = {}
        for frame in range(planned.case.frames):
            role = self.role(planned, frame)
            if role:
                roles[frame] = role
        for frame, image in iter_frames(planned, list(roles)):
            yield frame, image, planned.label(frame), roles[frame]

    def path(self, relative: str) -> Path:
        path = self.root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    def write_png(self, relative: str, image: np.ndarray) -> None:
        write_png(self.path(relative), image)

    def write_text(self, relative: str, text: str) -> None:
        self.path(relative).write_text(text, encoding="utf-8", newline="\n")

    def write_json(self, relative: str, obj) -> None:
        write_json_atomic(self.path(relative), obj)

    def label_attributes(self, planned: PlannedCase, label: FrameLabel) -> dict:
        """Status and provenance of a label, de-identified when asked: who decided it, and the
        readings it was made from (``readings``, see ``reading_origins``)."""
        return {
            "status": label.status,
            "trusted": label.trusted,
            "source": label.source,
            "reviewer": self.deid.reviewer(label.reviewer),
            "reason": self.deid.free_text(label.reason, planned.identifying),
            "flags": list(self.deid.flags(label.flags)),
            "readings": self.reading_origins(label),
        }

    def reading_origins(self, label: FrameLabel) -> dict:
        """Annotator A's and B's readings behind a label: ``{"a": {"reader", "from", "file"}, "b": ...}``,
        ``from`` being ``labelme`` (with the file, relative to the annotator folder's parent) or ``browser``;
        None for a side that has no reading. De-identified: readers by pseudonym, no file names."""
        def origin(found):
            if found is None:
                return None
            record = found.to_dict(with_file=not self.deid.enabled)
            record["reader"] = self.deid.reviewer(found.reader)
            return record

        return {"a": origin(label.reading_a), "b": origin(label.reading_b)}

    def frame_key(self, label: FrameLabel) -> str:
        return self.deid.frame_key(label.frame_key)

    def sequence_info(self, planned: PlannedCase) -> dict:
        case = planned.case
        info = {
            "name": planned.name,
            "split": planned.split,
            "frames": case.frames,
            "height": case.height,
            "width": case.width,
            "pixel_spacing_mm": case.pixel_spacing_mm,
            "spacing_source": case.spacing_source,
            "frame_time_ms": case.frame_time_ms,
        }
        if not self.deid.enabled:
            info["source"] = str(case.sequence_path)
        return info


def write_png(path: str | os.PathLike, image: np.ndarray) -> None:
    """A pixel-only PNG: OpenCV writes IHDR, IDAT and IEND, no text or time chunks."""
    import cv2

    if image.dtype != np.uint8 or image.ndim != 2:
        raise ValueError(f"expected a 2-D uint8 frame, got {image.dtype} {image.shape}")
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise TiptrackError("could not encode a frame as PNG", path)
    Path(path).write_bytes(encoded.tobytes())


def iter_frames(planned: PlannedCase, frames: Sequence[int]) -> Iterator[tuple[int, np.ndarray]]:
    """The display frames (uint8, as reviewers saw them) of a case's source sequence."""
    from annotations.sequence import open_sequence

    sequence = open_sequence(planned.case.sequence_path)
    try:
        for index in frames:
            yield index, sequence.frame(index)
    finally:
        sequence.close()


def _read_header(case: ReconciledCase):
    """The source's DICOM header (or None), after checking it is still the file imported."""
    from annotations.sequence import open_sequence

    sequence = open_sequence(case.sequence_path)
    try:
        found = (len(sequence), sequence.height, sequence.width)
        if found != (case.frames, case.height, case.width):
            raise BadInputError(
                f"case {case.name!r} expects {case.frames} frames of {case.width}x{case.height}, the source has "
                f"{found[0]} of {found[2]}x{found[1]}; was it changed after import?",
                case.sequence_path,
            )
        return sequence.header()
    finally:
        sequence.close()


def plan_cases(cases: Sequence[ReconciledCase], options: ExportOptions, deid: Deidentifier) -> list[PlannedCase]:
    if not cases:
        raise BadInputError("nothing to export: the workspace has no cases")
    names = [c.name for c in cases]
    if len(set(names)) != len(names):
        raise BadInputError("two cases have the same name", ", ".join(sorted({n for n in names if names.count(n) > 1})))
    headers = {c.name: _read_header(c) for c in cases}
    # Cases of one patient stay together; without a PatientID each case is its own patient.
    groups = {}
    for case in cases:
        patient_id = str(getattr(headers[case.name], "PatientID", "") or "").strip() if headers[case.name] is not None else ""
        groups[case.name] = f"patient:{patient_id}" if patient_id else f"case:{case.name}"
    splits = assign_splits(groups, options.split_fractions, options.seed)
    planned = []
    taken: set[str] = set()
    for case in cases:
        name = deid.case_name(case.name)
        base, suffix = name, 2
        while name in taken:  # two names that became equal once made file-safe
            name, suffix = f"{base}_{suffix}", suffix + 1
        taken.add(name)
        planned.append(
            PlannedCase(
                case=case,
                name=name,
                split=splits[case.name],
                identifying=identifying_values(headers[case.name]),
                labels={label.frame: label for label in case.labels},
            )
        )
    return planned


# --- the driver ---------------------------------------------------------------------
@dataclass(frozen=True)
class ExportResult:
    path: Path
    manifest: dict


FormatWriter = Callable[[ExportContext], None]


def protected_paths(cases: Sequence[ReconciledCase], workspace: str | os.PathLike | None = None) -> list[tuple[str, str]]:
    """(what, path) of everything an export must not write over: the workspace and every
    case's sequence and annotator folders."""
    protected = [] if workspace is None else [("the workspace", str(workspace))]
    for case in cases:
        protected.append((f"the sequence of case {case.name!r}", case.sequence_path))
        for what, folder in (("annotator A's folder", case.a_dir), ("annotator B's folder", case.b_dir)):
            if folder:
                protected.append((f"{what} of case {case.name!r}", folder))
    return protected


def run_export(
    cases: Sequence[ReconciledCase],
    out: str | os.PathLike,
    options: ExportOptions,
    format_name: str,
    write_format: FormatWriter,
    protected: Sequence[tuple[str, str | os.PathLike]] = (),
) -> ExportResult:
    """Plan, let ``write_format`` fill a temporary folder, add the shared files, rename.

    ``protected`` adds (what, path) pairs to the cases' own sources that ``out`` must keep
    clear of (the workspace folder).
    """
    check_destination(out, [*protected, *protected_paths(cases)], "--out")
    out = Path(out).absolute()
    if out.exists() and not out.is_dir():
        raise BadInputError("the export path exists and is not a folder", out)
    if out.exists() and any(out.iterdir()):
        if not options.overwrite:
            raise BadInputError("the export folder already exists; choose a new --out or pass --overwrite", out)
        check_replaceable(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        temporary = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    except OSError as exc:
        raise BadInputError(f"cannot create the export folder ({exc.strerror or exc})", out.parent) from None
    try:
        deid = Deidentifier(options.deidentify, options.pseudonym_key, keep_free_text=options.keep_free_text)
        context = ExportContext(
            root=temporary,
            final_path=out,
            format=format_name,
            options=options,
            cases=plan_cases(cases, options, deid),
            deid=deid,
        )
        write_format(context)
        context.write_json("splits.json", {
            "seed": options.seed,
            "fractions": dict(zip(SPLITS, options.split_fractions)),
            "grouping": "patient (PatientID) where the header has one, else case",
            **{split: [p.name for p in context.cases if p.split == split] for split in SPLITS},
        })
        context.write_text("decisions.csv", decisions_csv(context))
        manifest = build_manifest(context)
        context.write_json("manifest.json", manifest)
        if options.deidentify:
            identifying = frozenset().union(*(p.identifying for p in context.cases))
            leaks = find_leaks(temporary, identifying)
            if leaks:
                raise TiptrackError(
                    f"de-identification check failed: an identifying value would be exported in {len(leaks)} file(s), "
                    f"first {leaks[0]}; nothing was written",
                    out,
                )
        _move_into_place(temporary, out, options.overwrite)
    except OSError as exc:  # disk full, permissions: the user's to fix, not a traceback
        shutil.rmtree(temporary, ignore_errors=True)
        raise TiptrackError(f"cannot write the export ({exc.strerror or exc}); nothing was written", exc.filename or out) from None
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    return ExportResult(path=out, manifest=manifest)


def _move_into_place(temporary: Path, out: Path, overwrite: bool) -> None:
    if not overwrite:
        # rename(2) replaces a missing or empty folder and refuses a non-empty one, so an
        # export that another process finished meanwhile is never replaced.
        try:
            os.rename(temporary, out)
        except OSError:
            raise BadInputError("the export folder appeared while exporting; choose a new --out or pass --overwrite", out) from None
        return
    if not out.exists():
        os.rename(temporary, out)
        return
    # Keep the old export until the new one is in place.
    previous = Path(tempfile.mkdtemp(prefix=f".{out.name}.previous-", dir=out.parent))
    previous.rmdir()
    os.rename(out, previous)
    try:
        os.rename(temporary, out)
    except BaseException:
        os.rename(previous, out)
        raise
    shutil.rmtree(previous, ignore_errors=True)
