"""``tiptrack serve WORKSPACE [--host 127.0.0.1] [--port 8080] [--token T]`` (cli-contract.md)."""

from __future__ import annotations

import argparse
import sys
import threading

NAME = "serve"
HELP = "serve the review UI of a workspace in the browser"
DESCRIPTION = """\
Serve the review UI of WORKSPACE: the frames with both annotators' boxes, the consensus,
the tracker's proposals and the final labels; review actions (buttons and hotkeys),
tracker runs, statistics and exports. Every action is written to the workspace before
the browser is told it is saved.

Every browser signs in with a reviewer's personal key (tiptrack reviewers add), on this
machine too. A workspace with one reviewer gets a sign-in link printed at each start (it
works while this server runs); a workspace with no roster yet (made before rosters) gets
one reviewer, named after the login name, reviewer and adjudicator, whose key and link are
printed once. Other reviewers use the key or link that tiptrack reviewers add printed.

By default the server listens on 127.0.0.1 only. With another --host it can be reached
from other machines; then a browser must also enter an access token (at least 16
characters; give one with --token, or one is generated and printed). Browsers connect
only from pages of this server's own address (--allow-origin adds one, e.g. a reverse
proxy's). See docs/security.md."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    add_server_arguments(parser)


def add_server_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0 for every interface, "
                             "which requires an access token)")
    parser.add_argument("--port", type=int, default=8080,
                        help="port to listen on (default 8080; a busy port becomes the next free one, see the printed URL)")
    parser.add_argument("--token", default=None,
                        help="access token browsers must enter, at least 16 characters (default: none on 127.0.0.1, "
                             "generated and printed otherwise)")
    parser.add_argument("--allow-origin", metavar="URL", action="append", default=[],
                        help="also accept browsers on pages of this origin, e.g. https://review.example.org (repeatable)")


def first_reviewer(workspace):
    """A workspace without a roster (made before rosters) gets one reviewer, so that its user
    is not locked out: named after the login name, reviewer and adjudicator. Returns
    (reviewer, secret), or None when the workspace has a roster."""
    from annotations.errors import BadInputError
    from annotations.roster import ADJUDICATOR, REVIEWER, Role
    from annotations.store_records import default_user

    if workspace.reviewers():
        return None
    roles = [Role(REVIEWER), Role(ADJUDICATOR)]
    try:
        return workspace.add_reviewer(default_user(), roles, added_by="tiptrack serve")
    except BadInputError:  # a login name that is no reviewer's name (empty, invisible characters)
        return workspace.add_reviewer("reviewer", roles, added_by="tiptrack serve")


def serve(workspace, host: str, port: int, token: str | None, allowed_origins=()) -> int:
    """Start the review server for ``workspace`` and run until interrupted."""
    from annotations.errors import BadInputError, printable
    from annotations.store import Workspace
    from app.loopback import is_loopback
    from app.ui.server import ReviewApp, access_token
    from app.ui.sign_in import sign_in_link

    if not 0 <= port <= 65535:
        raise BadInputError(f"port must be in 0..65535 (0: any free port), got {port}", "--port")
    token, generated = access_token(host, token)
    with Workspace.open(workspace) as opened:
        created = first_reviewer(opened)
    if not is_loopback(host):
        print(f"tiptrack: warning: serving on {host}, reachable from other machines; "
              f"browsers must enter the access token first", file=sys.stderr)
    app = ReviewApp(workspace, host=host, port=port, token=token, allowed_origins=tuple(allowed_origins))
    print(f"tiptrack review UI: {app.url}", flush=True)
    if token is not None:
        print(f"access token{' (generated)' if generated else ''}: {token}", flush=True)
    reviewers = app.workspace.reviewers()
    if created is not None:
        reviewer, secret = created
        print(f"the workspace had no reviewers: added {printable(reviewer.name)} ({reviewer.describe_roles()}); "
              f"tiptrack reviewers add adds others", flush=True)
        print(f"sign-in key of {printable(reviewer.name)} (shown once, keep it): {secret}", flush=True)
        print(f"sign in: {sign_in_link(app.url, key=secret, token=token)}", flush=True)
    elif len(reviewers) == 1:
        secret = app.issue_link_secret(reviewers[0].name)
        print(f"sign in as {printable(reviewers[0].name)} (this link works while this server runs): "
              f"{sign_in_link(app.url, key=secret, token=token)}", flush=True)
    else:
        print(f"{len(reviewers)} reviewers: each signs in with their own key or link (tiptrack reviewers add, "
              f"tiptrack reviewers new-secret)", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
    return 0


def run(args: argparse.Namespace) -> int:
    return serve(args.workspace, args.host, args.port, args.token, args.allow_origin)
