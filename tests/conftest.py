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


# Weights pinned by the tests of the search mechanisms (see tests/tracker/weights/).
TRACKER_WEIGHTS = REPO_ROOT / "tests" / "tracker" / "weights"
ONE_NETWORK = TRACKER_WEIGHTS / "seed5-32runs.pt"
PREVIOUS_NETWORK = TRACKER_WEIGHTS / "n128-s2.pt"
AVERAGED_NETWORK = TRACKER_WEIGHTS / "average-of-four.pt"

@pytest.fixture(scope="session")
def one_network() -> str:
    """One network that needs the search mechanisms: training seed 5 on 32 synthetic runs
    (``tiptrack train --out runs/s5 --synthetic 32 --epochs 20 --seed 5`` writes the same
    state dict; it was the first member of the release before, ``siamese-light-c0af80e89422``).
    The runs of the mechanism tests were chosen on it, where it loses the tip without the
    mechanism; the shipped weights, trained on more runs, lose most of those runs far less
    often, and keep several of them without any mechanism."""
    return str(ONE_NETWORK)


@pytest.fixture(scope="session")
def previous_network() -> str:
    """The network shipped before the average of its fine-tunes: training seed 2 on 128 synthetic
    runs, the release ``siamese-light-37874ebf9add`` bit for bit (``make weights`` makes the same
    state dict as ``runs/n128-s2/parent.pt``). The runs of the tests that show a mechanism with it
    were chosen where it loses the tip without the mechanism; the shipped average of its
    fine-tunes does not lose them the same way (it keeps 9715 without the walk)."""
    return str(PREVIOUS_NETWORK)


@pytest.fixture(scope="session")
def averaged_network() -> str:
    """The network shipped at stops 26-37: the mean of four fine-tunes of ``previous_network``, which learnt
    the synthetic labels of before stop 37, as the release of stop 35 wrote it (``siamese-light-766c07e8ea45``
    bit for bit, its confidence fitted for the mirror average; ``make weights`` makes its state dict as
    ``runs/g1/default.pt``). The runs of the tests that show a mechanism with it were chosen where it loses
    the tip without the mechanism; the shipped network, four fine-tunes of it on the corrected labels, does
    not lose them."""
    return str(AVERAGED_NETWORK)
