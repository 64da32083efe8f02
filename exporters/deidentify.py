"""De-identification of exports (``tiptrack export --deidentify``).

What a de-identified export holds, and why it cannot leak:

- The DICOM header is anonymized with ``dicomanonymizer`` (the DICOM PS3.15 Annex E
  basic profile, maintained by Kitware), never with a hand-made tag list. The values the
  profile removes or replaces are the *identifying values* of that case; they are used
  to scrub free text (review reasons) and to check the finished export.
- Case names, frame keys (SOPInstanceUID or source file name) and reviewer names are
  replaced by pseudonyms: an HMAC-SHA256 of the original under a key. The key is random
  for every export unless the caller gives one (``--pseudonym-key``) to get the same
  pseudonyms across exports; it is never written into the export, so a pseudonym cannot
  be reversed by hashing guessed patient IDs.
- Source paths are never written (a path often carries the patient's name or ID).
- Images are written as pixel-only PNGs (no text chunks), see ``common.write_png``.
- Free text (a reviewer's reason) can hold anything: a birth date, a street, a hospital
  that no header names. It is dropped, unless the caller keeps it (``--keep-free-text``);
  then every identifying value of the header is scrubbed from it, which cannot catch what
  the header does not hold. Flags outside the protocol's vocabulary are dropped too. The
  manifest says which (``options.free_text``: dropped or scrubbed).
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import hmac
import io
import os
import re
import warnings
from typing import Iterable

from pydicom.dataset import Dataset

from annotations.safe_paths import safe_file_name

# Value representations whose values can carry text a person could be identified by. Numbers
# (DS, IS), times, ages and coded strings are left to the profile: as text they identify no
# one, and short numbers would match exported coordinates by chance.
_TEXT_VRS = frozenset({"AE", "DA", "DT", "LO", "LT", "PN", "SH", "ST", "UC", "UI", "UR", "UT"})
# Shorter values ("M", "XA", "72") are not identifying on their own and would match everywhere.
_MIN_VALUE_LENGTH = 3
REMOVED = "[removed]"


def anonymized_header(header: Dataset) -> Dataset:
    """A copy of ``header`` after the PS3.15 basic profile (the original is untouched)."""
    anonymized = copy.deepcopy(header)
    # The library prints a line for every tag it cannot get; that is not for our users.
    # pydicom warns about every malformed value it touches (old files have many).
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from dicomanonymizer import anonymize_dataset

        anonymize_dataset(anonymized, delete_private_tags=True)
    return anonymized


def identifying_values(header: Dataset | None) -> frozenset[str]:
    """Every text value that the basic profile removes or replaces in ``header``.

    Person names also contribute their components (``Family^Given`` -> both parts),
    since free text rarely spells a name in DICOM's caret form.
    """
    if header is None:
        return frozenset()
    values: set[str] = set()
    _collect_changed(header, anonymized_header(header), values)
    return frozenset(v for v in values if len(v) >= _MIN_VALUE_LENGTH)


def _collect_changed(original: Dataset, anonymized: Dataset | None, into: set[str]) -> None:
    for element in original:
        if element.tag == 0x7FE00010:  # pixel data
            continue
        kept = None if anonymized is None else anonymized.get(element.tag)
        if element.VR == "SQ":
            kept_items = list(kept.value) if kept is not None and kept.VR == "SQ" else []
            for index, item in enumerate(element.value):
                _collect_changed(item, kept_items[index] if index < len(kept_items) else None, into)
            continue
        if element.VR not in _TEXT_VRS:
            continue
        if kept is not None and kept.value == element.value:
            continue
        into.update(_text_values(element.value, element.VR))


def _text_values(value, vr: str) -> Iterable[str]:
    items = value if isinstance(value, (list, tuple)) or type(value).__name__ == "MultiValue" else [value]
    for item in items:
        text = str(item).strip()
        if not text:
            continue
        yield text
        if vr == "PN":
            for part in re.split(r"[\^=]", text):
                if part.strip():
                    yield part.strip()


class Deidentifier:
    """Turns what an export would write into what a de-identified export may write.

    With ``enabled=False`` every method returns its input (apart from making case names
    safe as file names), so exporters call it unconditionally.
    """

    def __init__(self, enabled: bool, key: str | bytes | None = None, *, keep_free_text: bool = False):
        self.enabled = enabled
        self.keep_free_text = keep_free_text
        if key is None:
            key = os.urandom(32)
        self._key = key.encode("utf-8") if isinstance(key, str) else bytes(key)

    def pseudonym(self, kind: str, original: str, length: int = 12) -> str:
        digest = hmac.new(self._key, f"{kind}\0{original}".encode("utf-8"), hashlib.sha256).hexdigest()
        return f"{kind}_{digest[:length]}"

    def case_name(self, name: str) -> str:
        return self.pseudonym("case", name) if self.enabled else safe_file_name(name)

    def frame_key(self, key: str) -> str:
        return self.pseudonym("frame", key, length=16) if self.enabled else key

    def reviewer(self, name: str | None) -> str | None:
        # Reviewers are physicians, and physicians' names are identifying in PS3.15.
        if name is None or not self.enabled:
            return name
        return self.pseudonym("reviewer", name, length=8)

    @property
    def free_text_policy(self) -> str:
        """What happens to free text: ``kept`` (not de-identified), ``dropped`` or ``scrubbed``."""
        if not self.enabled:
            return "kept"
        return "scrubbed" if self.keep_free_text else "dropped"

    def free_text(self, text: str | None, identifying: Iterable[str]) -> str | None:
        """``text`` as the export may hold it: dropped (None) when de-identifying, or with every
        identifying value (any case) replaced by ``[removed]`` when free text is kept."""
        if text is None or not self.enabled:
            return text
        if not self.keep_free_text:
            return None
        for value in sorted(set(identifying), key=len, reverse=True):
            text = re.sub(re.escape(value), REMOVED, text, flags=re.IGNORECASE)
        return text

    def flags(self, flags: Iterable[str]) -> tuple[str, ...]:
        """A label's flags; de-identified, only the protocol's own names (a flag is no place for a note)."""
        if not self.enabled:
            return tuple(flags)
        from annotations.protocol import KNOWN_FLAGS

        return tuple(flag for flag in flags if flag in KNOWN_FLAGS)


def find_leaks(root: str | os.PathLike, identifying: Iterable[str]) -> list[str]:
    """Every file whose name or bytes hold an identifying value verbatim (the value itself
    is not repeated in the answer, which may end up in a log).

    Used after a de-identified export is written, before it is renamed into place: a
    leak fails the export instead of shipping it. Values are searched exactly as the
    header spells them (generic header words such as "TEST" or "Unknown" then do not
    collide with the export's own lower-case vocabulary), and only where a chance match
    is practically impossible: values with a letter and at least four characters (five
    in file contents), or of eight characters or more with at least four different ones
    (dates, long IDs; a six-digit time would turn up by chance in a page of checksums).
    """
    def searchable(value: str, shortest_with_letter: int) -> bool:
        if re.search(r"[A-Za-z]", value) and len(value) >= shortest_with_letter:
            return True
        return len(value) >= 8 and len(set(value)) >= 4

    values = {v.strip() for v in identifying if v.strip()}
    in_names = [v for v in values if searchable(v, 4)]
    in_contents = [v.encode("utf-8") for v in values if searchable(v, 5)]
    leaks: list[str] = []
    for folder, _, files in os.walk(root):
        for file_name in files:
            path = os.path.join(folder, file_name)
            relative = os.path.relpath(path, root)
            if any(v in relative for v in in_names):
                leaks.append(f"{relative} (file name)")
                continue
            with open(path, "rb") as handle:
                data = handle.read()
            if any(v in data for v in in_contents):
                leaks.append(relative)
    return leaks
