"""The roster: the people who may act in a workspace, their roles and their secrets.

Roles, as the double-confirmation protocol needs them (``annotations.protocol.review_outcome``
applies them):

* ``annotator_a`` / ``annotator_b`` of a given case: the person behind that case's reading
  A or B. They may save readings of their side of that case, and may never decide a frame
  they read, except by taking the other reader's box (agreeing with them).
* ``reviewer`` (the whole workspace): a second reader; decides frames with one reading or
  none (confirm a single reading, take a proposal, draw, mark the tip not visible).
* ``adjudicator`` (the whole workspace): decides any frame, disagreements and the
  overruling of an agreed label included.

Each reviewer has a personal secret, made here (192 random bits, URL-safe) and shown once;
the store keeps only its SHA-256. Names are unique after ``annotations.names.name_key``, so
a look-alike of a reviewer's name (another case, a zero-width space, a Cyrillic letter)
cannot be added as a second person.

These functions work inside the caller's transaction (``annotations.store.Workspace``
wraps them); every change to the roster is written to the audit log, never a secret.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass
from typing import Iterable

from annotations.errors import BadInputError
from annotations.names import checked_name, name_key
from annotations.store_records import now, write_audit

ANNOTATOR_A = "annotator_a"
ANNOTATOR_B = "annotator_b"
REVIEWER = "reviewer"
ADJUDICATOR = "adjudicator"
CASE_ROLES = (ANNOTATOR_A, ANNOTATOR_B)
WORKSPACE_ROLES = (REVIEWER, ADJUDICATOR)
ROLES = CASE_ROLES + WORKSPACE_ROLES

SECRET_BYTES = 24  # 32 URL-safe characters
MIN_SECRET_LENGTH = 16


@dataclass(frozen=True, order=True)
class Role:
    role: str
    case: str = ""  # the case of an annotator role; "" for reviewer and adjudicator

    def __str__(self) -> str:
        return f"{self.role} of {self.case}" if self.case else self.role


@dataclass(frozen=True)
class Reviewer:
    id: int
    name: str
    roles: tuple[Role, ...]

    def roles_on(self, case: str) -> frozenset[str]:
        """The roles this reviewer holds on ``case``: the workspace roles and that case's annotator roles."""
        return frozenset(role.role for role in self.roles if not role.case or role.case == case)

    def describe_roles(self) -> str:
        return ", ".join(str(role) for role in self.roles) or "no role"


def make_roles(*, reviewer: bool = False, adjudicator: bool = False, annotator_a: Iterable[str] = (),
               annotator_b: Iterable[str] = ()) -> tuple[Role, ...]:
    """Roles from the command line's options (annotator roles name their cases)."""
    roles = [Role(REVIEWER)] if reviewer else []
    roles += [Role(ADJUDICATOR)] if adjudicator else []
    for role, cases in ((ANNOTATOR_A, annotator_a), (ANNOTATOR_B, annotator_b)):
        for case in cases:
            if not str(case).strip():
                raise BadInputError(f"{role} needs a case name", f"--{role.replace('_', '-')}")
            roles.append(Role(role, str(case).strip()))
    return tuple(sorted(set(roles)))


def hash_secret(secret: str) -> str:
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def new_secret() -> str:
    return secrets.token_urlsafe(SECRET_BYTES)


def secret_matches(secret: str, digest: str) -> bool:
    return hmac.compare_digest(hash_secret(secret), digest)


# --- reading ----------------------------------------------------------------------------
def reviewers(connection) -> list[Reviewer]:
    rows = connection.execute("SELECT id, name FROM reviewers ORDER BY name_key").fetchall()
    return [_reviewer(connection, row) for row in rows]


def has_roster(connection) -> bool:
    return connection.execute("SELECT 1 FROM reviewers LIMIT 1").fetchone() is not None


def find_reviewer(connection, name: str) -> Reviewer | None:
    """The reviewer whose name is ``name`` after normalisation, or None."""
    row = connection.execute("SELECT id, name FROM reviewers WHERE name_key = ?", (name_key(name),)).fetchone()
    return None if row is None else _reviewer(connection, row)


def reviewer_by_secret(connection, secret: str) -> Reviewer | None:
    """The reviewer this secret belongs to, or None (too short a secret is nobody's)."""
    if not isinstance(secret, str) or len(secret.strip()) < MIN_SECRET_LENGTH:
        return None
    row = connection.execute("SELECT id, name FROM reviewers WHERE secret_sha256 = ?",
                             (hash_secret(secret.strip()),)).fetchone()
    return None if row is None else _reviewer(connection, row)


def annotator_of(connection, case: str, role: str) -> Reviewer | None:
    """The roster's person behind reading A or B of ``case`` (None when nobody holds the role)."""
    row = connection.execute(
        "SELECT r.id, r.name FROM reviewers r JOIN reviewer_roles o ON o.reviewer_id = r.id "
        "WHERE o.role = ? AND o.case_name = ?", (role, case),
    ).fetchone()
    return None if row is None else _reviewer(connection, row)


def _reviewer(connection, row) -> Reviewer:
    roles = connection.execute(
        "SELECT role, case_name FROM reviewer_roles WHERE reviewer_id = ? ORDER BY role, case_name", (row["id"],)
    ).fetchall()
    return Reviewer(row["id"], row["name"], tuple(Role(r["role"], r["case_name"]) for r in roles))


# --- changing -----------------------------------------------------------------------------
def add_reviewer(connection, name: str, roles: Iterable[Role], who: str) -> tuple[Reviewer, str]:
    """Add a reviewer; returns the reviewer and their secret (shown once, never stored)."""
    name = checked_name(name)
    roles = tuple(sorted(set(roles)))
    if not roles:
        raise BadInputError(
            "give the reviewer at least one role: --reviewer, --adjudicator, --annotator-a CASE or --annotator-b CASE",
            name,
        )
    for role in roles:
        if role.role not in ROLES:
            raise BadInputError(f"unknown role {role.role!r}; known: {', '.join(ROLES)}", name)
        if (role.role in CASE_ROLES) != bool(role.case):
            raise BadInputError(f"{role.role} {'needs' if role.role in CASE_ROLES else 'takes no'} case", name)
    both = {role.case for role in roles if role.role == ANNOTATOR_A} & {role.case for role in roles if role.role == ANNOTATOR_B}
    if both:
        raise BadInputError(f"one person cannot be annotator A and B of {', '.join(sorted(both))}: "
                            "double confirmation needs two readers", name)
    existing = find_reviewer(connection, name)
    if existing is not None:
        shown = "" if existing.name == name else f" (as {existing.name!r}, which reads the same)"
        raise BadInputError(f"the roster already has this reviewer{shown}; remove them first or choose another name", name)
    for role in roles:
        if role.case:
            holder = annotator_of(connection, role.case, role.role)
            if holder is not None:
                raise BadInputError(f"{holder.name} is already {role}", name)
    secret = new_secret()
    reviewer_id = connection.execute(
        "INSERT INTO reviewers (name, name_key, secret_sha256, created_at) VALUES (?, ?, ?, ?)",
        (name, name_key(name), hash_secret(secret), now()),
    ).lastrowid
    connection.executemany(
        "INSERT INTO reviewer_roles (reviewer_id, role, case_name) VALUES (?, ?, ?)",
        [(reviewer_id, role.role, role.case) for role in roles],
    )
    write_audit(connection, who, "reviewer_added", None, None, None, {"name": name, "roles": [str(r) for r in roles]})
    return Reviewer(reviewer_id, name, roles), secret


def remove_reviewer(connection, name: str, who: str) -> Reviewer:
    """Take a reviewer off the roster; their decisions stay, under their name."""
    reviewer = _existing(connection, name)
    connection.execute("DELETE FROM reviewer_roles WHERE reviewer_id = ?", (reviewer.id,))
    connection.execute("DELETE FROM reviewers WHERE id = ?", (reviewer.id,))
    write_audit(connection, who, "reviewer_removed", None, None,
                {"name": reviewer.name, "roles": [str(r) for r in reviewer.roles]}, None)
    return reviewer


def replace_secret(connection, name: str, who: str) -> tuple[Reviewer, str]:
    """A new secret for a reviewer; the old one stops working at once."""
    reviewer = _existing(connection, name)
    secret = new_secret()
    connection.execute("UPDATE reviewers SET secret_sha256 = ? WHERE id = ?", (hash_secret(secret), reviewer.id))
    write_audit(connection, who, "reviewer_new_secret", None, None, None, {"name": reviewer.name})
    return reviewer, secret


def _existing(connection, name: str) -> Reviewer:
    reviewer = find_reviewer(connection, name)
    if reviewer is None:
        raise BadInputError(f"no reviewer named {name!r} in this workspace's roster", "reviewer")
    return reviewer
