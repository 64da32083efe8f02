"""The few exception types tiptrack raises for bad input.

Each carries the path (or other place) it is about and the reason, so that the
command line can print one line, ``tiptrack: error: WHAT (WHERE)``, and exit 2.
"""

from __future__ import annotations

import os


class TiptrackError(Exception):
    """Base class: something the user gave us cannot be used as it is."""

    exit_code = 2

    def __init__(self, reason: str, where: str | os.PathLike | None = None):
        self.reason = str(reason)
        self.where = None if where is None else str(where)
        super().__init__(str(self))

    def __str__(self) -> str:
        return self.reason if self.where is None else f"{self.reason} ({self.where})"


class BadInputError(TiptrackError):
    """A file or folder is missing, unreadable or malformed, or an option value is unknown."""


class UnsupportedEncodingError(BadInputError):
    """Pixel data in an encoding that no installed decoder handles."""


class ConflictError(TiptrackError):
    """Another actor changed the state this action was based on."""
