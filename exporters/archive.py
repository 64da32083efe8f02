"""An export folder as one zip (the review UI offers exports as a download)."""

from __future__ import annotations

import io
import os
import shutil
import zipfile
from pathlib import Path

from annotations.atomic import atomic_replace
from annotations.errors import BadInputError

# PNGs are already compressed; deflating them again costs time and saves nothing.
_STORED_SUFFIXES = {".png", ".jpg", ".jpeg"}


def zip_folder(folder: str | os.PathLike) -> bytes:
    """The zip of ``folder`` as bytes (entries under ``<folder name>/``, sorted, no timestamps)."""
    buffer = io.BytesIO()
    _write_archive(Path(folder), buffer)
    return buffer.getvalue()


def write_zip(folder: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Zip ``folder`` into the file ``path``, streamed (an export can be larger than memory
    should hold), appearing whole or not at all."""
    with atomic_replace(path) as temporary, open(temporary, "wb") as handle:
        _write_archive(Path(folder), handle)
    return Path(path)


def _write_archive(folder: Path, handle) -> None:
    if not folder.is_dir():
        raise BadInputError("not an export folder", folder)
    with zipfile.ZipFile(handle, "w") as archive:
        for path in sorted(folder.rglob("*")):
            if not path.is_file():
                continue
            info = zipfile.ZipInfo(f"{folder.name}/{path.relative_to(folder).as_posix()}", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_STORED if path.suffix.lower() in _STORED_SUFFIXES else zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            with open(path, "rb") as source, archive.open(info, "w") as target:
                shutil.copyfileobj(source, target, 1 << 20)
