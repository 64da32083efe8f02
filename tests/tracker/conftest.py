"""Weights shared by the tracker tests."""

from __future__ import annotations

import pytest

from tracker.models.weights import DEFAULT_WEIGHTS, save_member


@pytest.fixture(scope="session")
def one_network(tmp_path_factory) -> str:
    """The shipped ensemble's first member alone (the network of training seed 5): the runs that
    show what a search mechanism does for one network. The ensemble loses those runs far less
    often, and keeps several of them without the mechanism."""
    path = tmp_path_factory.mktemp("weights") / "member0.pt"
    save_member(path, DEFAULT_WEIGHTS, 0)
    return str(path)
