"""An export folder as one zip (the review UI offers exports as a download)."""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path

from annotations.atomic import write_bytes_atomic
from annotations.errors import BadInputError

# PNGs are already compressed; deflating them again costs time and saves nothing.
_STORED_SUFFIXES = {".png", ".jpg", ".jpeg"}


def zip_folder(folder: str | os.PathLike) -> bytes:
    """The zip of ``folder``, entries under ``<folder name>/``, in sorted order."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BadInputError("not an export folder", folder)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for path in sorted(folder.rglob("*")):
            if not path.is_file():
                continue
            name = f"{folder.name}/{path.relative_to(folder).as_posix()}"
            method = zipfile.ZIP_STORED if path.suffix.lower() in _STORED_SUFFIXES else zipfile.ZIP_DEFLATED
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))  # no local time in the archive
            info.compress_type = method
            info.external_attr = 0o644 << 16
            archive.writestr(info, path.read_bytes())
    return buffer.getvalue()


def write_zip(folder: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Zip ``folder`` into the file ``path`` (appears whole or not at all)."""
    return write_bytes_atomic(path, zip_folder(folder))
