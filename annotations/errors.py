"""The few exception types tiptrack raises for bad input.

Each carries the path (or other place) it is about and the reason, so that the
command line can print one line, ``tiptrack: error: WHAT (WHERE)``, and exit 2.
"""

from __future__ import annotations

import os
import unicodedata

# Characters a terminal or a log would act on instead of showing: controls (newline, ESC of
# an ANSI sequence), invisible format characters (bidi overrides, zero-width), separators.
_UNSHOWN = frozenset({"Cc", "Cf", "Zl", "Zp"})


def printable(text: object) -> str:
    """``text`` with every control or invisible character written as an escape (``\\n``,
    ``\\x1b``, ``\\u202e``), so that a file name cannot rewrite a terminal line or a log."""
    text = str(text)
    if all(unicodedata.category(character) not in _UNSHOWN for character in text):
        return text
    return "".join(
        character if unicodedata.category(character) not in _UNSHOWN else character.encode("unicode_escape").decode("ascii")
        for character in text
    )


class TiptrackError(Exception):
    """Base class: something the user gave us cannot be used as it is."""

    exit_code = 2

    def __init__(self, reason: str, where: str | os.PathLike | None = None):
        self.reason = str(reason)
        self.where = None if where is None else str(where)
        super().__init__(str(self))

    def __str__(self) -> str:
        text = self.reason if self.where is None else f"{self.reason} ({self.where})"
        return printable(text)


class BadInputError(TiptrackError):
    """A file or folder is missing, unreadable or malformed, or an option value is unknown."""


class UnsupportedEncodingError(BadInputError):
    """Pixel data in an encoding that no installed decoder handles."""


class ConflictError(TiptrackError):
    """Another actor changed the state this action was based on."""


class StorageError(TiptrackError):
    """The workspace database could not be written or read (read-only, disk full, locked, damaged)."""
