"""Shared fixtures. Real X-ray samples are read from ../shared/real-xa beside the
checkout and never copied into the project; tests that need them skip without them."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
REAL_XA_DIR = REPO_ROOT.parent / "shared" / "real-xa"


@pytest.fixture(scope="session")
def real_xa_dir() -> Path:
    if not REAL_XA_DIR.is_dir():
        pytest.skip(f"real X-ray samples not present at {REAL_XA_DIR} (they are not shipped with tiptrack)")
    return REAL_XA_DIR

