"""Where an export may be written, and what ``--overwrite`` may remove.

An export never writes into, over or around what it exports from: a destination (the
export folder, the zip file) that is, contains or lies inside the workspace or any case's
source files (the sequence, both annotator folders) is refused before anything is written,
following symlinks and recognising a hard link to a protected file. ``--overwrite``
replaces an earlier tiptrack export only: a folder whose manifest.json is not tiptrack's,
or that holds a file its manifest does not list, is left as it is.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterable

from annotations.errors import BadInputError

MANIFEST = "manifest.json"


def _forms(path: str | os.PathLike) -> set[Path]:
    """A path as written (absolute, normalised) and with every symlink resolved."""
    absolute = Path(os.path.normpath(os.path.abspath(path)))
    return {absolute, Path(os.path.realpath(absolute))}


def _related(left: Path, right: Path) -> str | None:
    if left == right:
        return "is"
    if right in left.parents:
        return "lies inside"
    if left in right.parents:
        return "contains"
    return None


def check_destination(path: str | os.PathLike, protected: Iterable[tuple[str, str | os.PathLike]], option: str) -> None:
    """Refuse ``path`` when it is, contains or lies inside a protected path.

    ``protected`` holds (what, path) pairs, e.g. ("the workspace", folder); ``option`` names
    the command-line option in the message.
    """
    candidates = _forms(path)
    for what, other in protected:
        for mine in candidates:
            for theirs in _forms(other):
                relation = _related(mine, theirs)
                if relation is not None:
                    raise BadInputError(
                        f"{option} {relation} {what} ({theirs}); an export never writes over what it exports from",
                        path,
                    )
    try:
        info = os.stat(path)
    except OSError:
        return
    if info.st_nlink < 2 or not os.path.isfile(path):
        return
    # A hard link: another name of a protected file would be replaced through this one.
    for what, other in protected:
        for found in _files_under(other):
            try:
                same = os.path.samestat(info, os.stat(found))
            except OSError:
                continue
            if same:
                raise BadInputError(f"{option} is a link to {what} ({found})", path)


def _files_under(path: str | os.PathLike, limit: int = 100_000):
    if os.path.isfile(path):
        yield path
        return
    seen = 0
    for root, _, files in os.walk(path):
        for name in files:
            seen += 1
            if seen > limit:
                return
            yield os.path.join(root, name)


def check_replaceable(folder: Path) -> None:
    """Refuse to replace ``folder`` unless it holds an earlier tiptrack export and nothing else."""
    manifest_path = folder / MANIFEST
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        manifest = None
    if not isinstance(manifest, dict) or manifest.get("tool") != "tiptrack" or not isinstance(manifest.get("files"), dict):
        raise BadInputError(
            "--overwrite replaces an earlier tiptrack export only, and this folder has no tiptrack manifest.json; "
            "choose a new --out", folder)
    listed = set(manifest["files"]) | {MANIFEST}
    for root, folders, files in os.walk(folder):
        for name in files + [entry for entry in folders if os.path.islink(os.path.join(root, entry))]:
            relative = Path(os.path.relpath(os.path.join(root, name), folder)).as_posix()
            if relative not in listed:
                raise BadInputError(
                    f"--overwrite replaces an earlier tiptrack export only, and {relative!r} is not one of its files "
                    "(its manifest does not list it); move it away or choose a new --out", folder)
