"""What the commands share when they write their results.

The module name starts with ``_``, so the dispatcher does not take it for a command.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

from annotations.errors import BadInputError


@contextmanager
def writing(where: str | os.PathLike, what: str = "the output"):
    """Turn an OSError while writing ``what`` (a parent that is a file, no permission, a
    full disk) into the contract's one-line error naming ``where``, not a traceback."""
    try:
        yield
    except OSError as exc:
        raise BadInputError(f"cannot write {what}: {exc.strerror or exc}", where) from exc
