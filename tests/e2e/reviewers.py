"""The reviewers of the browser tests' demo workspace, and their sign-in keys.

The demo template (tests/e2e/conftest.py) adds them to its roster once per test run; the
keys are random, so they are kept here for ``ReviewPage.sign_in`` to type."""

from __future__ import annotations

REVIEWERS = ("alice", "bob", "carol", "dave", "erin", "ines", "kim", "lee", "mia", "noor", "olga", "pia", "quinn",
             "rosa", "sam")
SECRETS: dict[str, str] = {}


def add_test_reviewers(folder) -> None:
    from annotations.roster import ADJUDICATOR, REVIEWER, Role
    from annotations.store import Workspace

    with Workspace.open(folder) as workspace:
        for name in REVIEWERS:
            _, SECRETS[name] = workspace.add_reviewer(name, [Role(REVIEWER), Role(ADJUDICATOR)], added_by="tests")
