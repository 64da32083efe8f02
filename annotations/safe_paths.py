"""Following paths found in user files without ever leaving a given root folder.

Paths written inside annotation files (LabelMe's ``imagePath``) and symlinks in annotator
folders are data, not instructions: ``../../etc/passwd``, ``/etc/passwd``, ``C:\\x.png`` or a
link to elsewhere must not make tiptrack open, or even stat, anything outside the folder
it was pointed at. Decisions are taken on the text of a path before anything is looked up.
"""

from __future__ import annotations

import os
import posixpath
import re
import stat
from pathlib import Path

from annotations.errors import BadInputError

MAX_SYMLINK_HOPS = 16

_DRIVE_PATH = re.compile(r"^[A-Za-z]:")  # C:\x.png, C:x.png, C:/x.png
_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


def safe_file_name(name: str) -> str:
    """``name`` (a case name) reduced to characters every file system and zip tool accepts:
    letters, digits, '.', '_' and '-'; never empty."""
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return cleaned or "case"


def is_within(path: Path, root: Path) -> bool:
    """Lexically: ``path`` is ``root`` or below it (both absolute and normalised)."""
    return path == root or root in path.parents


def unsafe_relative_path_reason(what: str, text: str, folder: Path, root: Path) -> str | None:
    """Why the path ``text`` (relative to ``folder``) may not be followed, or None when it is safe.

    Absolute paths in any spelling (POSIX, Windows drive, UNC, rooted backslash, URL) are
    refused outright; relative ones (either slash) must, after normalisation, stay inside
    ``root``. ``what`` names the value in the message, e.g. "imagePath".
    """
    shown = repr(text) if len(text) <= 240 else repr(text[:237]) + "..."
    if "\x00" in text:
        return f"{what} {shown} contains a NUL character"
    if text.startswith(("/", "\\")) or _DRIVE_PATH.match(text) or _URL.match(text):
        return f"{what} {shown} is an absolute path; only paths relative to the JSON file are followed"
    relative_folder = Path(os.path.relpath(folder, root)).as_posix()
    joined = posixpath.normpath(posixpath.join(relative_folder, text.replace("\\", "/")))
    if joined == ".." or joined.startswith("../"):
        return f"{what} {shown} leads outside the annotator folder's parent ({root.name or root})"
    return None


def resolve_within(path: Path, root: Path) -> Path:
    """``path`` with every symlink followed, refusing any step that leaves ``root``.

    Like os.path.realpath, but each link target is checked as text before it is looked up,
    so nothing outside ``root`` is opened or stat'ed. ``root`` must already be a real path.
    """
    normalized = Path(os.path.normpath(path))
    if not is_within(normalized, root):
        raise BadInputError(f"the file is outside {root}", path)
    pending = list(normalized.relative_to(root).parts)
    current = root  # always a real directory inside root
    hops = 0
    while pending:
        part = pending.pop(0)
        if part in ("", "."):
            continue
        if part == "..":
            if current == root:
                raise BadInputError(f"a symlink leads outside {root}", path)
            current = current.parent
            continue
        candidate = current / part
        try:
            mode = os.lstat(candidate).st_mode
        except FileNotFoundError:
            raise BadInputError(f"missing ({candidate.name} does not exist)", path) from None
        if not stat.S_ISLNK(mode):
            current = candidate
            continue
        hops += 1
        if hops > MAX_SYMLINK_HOPS:
            raise BadInputError("too many levels of symlinks", path)
        target = os.readlink(candidate)
        if os.path.isabs(target):
            target_path = Path(os.path.normpath(target))
            if not is_within(target_path, root):
                raise BadInputError(f"a symlink points outside {root}: {target!r}", path)
            pending = list(target_path.relative_to(root).parts) + pending
            current = root
        else:
            pending = list(Path(target).parts) + pending  # relative to the link's own folder
    return current


def read_bytes_within(path: Path, root: Path, shown_path: Path, max_bytes: int) -> bytes:
    """The bytes of a regular file that lies, after symlinks, inside ``root``.

    Errors name ``shown_path`` (the path as the user would recognise it).
    """
    try:
        real = resolve_within(path, root)
    except BadInputError as exc:
        raise BadInputError(exc.reason, shown_path) from None
    try:
        # O_NONBLOCK: a FIFO with a .json name must not hang the job; fstat below rejects it.
        fd = os.open(real, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise BadInputError(f"cannot open ({exc.strerror or exc})", shown_path) from None
    with os.fdopen(fd, "rb") as handle:
        info = os.fstat(handle.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise BadInputError("not a regular file", shown_path)
        if info.st_size > max_bytes:
            raise BadInputError(f"file of {info.st_size} bytes is too large", shown_path)
        try:
            return handle.read(max_bytes + 1)
        except OSError as exc:
            raise BadInputError(f"cannot read ({exc.strerror or exc})", shown_path) from None
