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

By default the server listens on 127.0.0.1 only. With another --host it can be reached
from other machines; then a browser must enter an access token before it is shown any
image or label (give one with --token, or one is generated and printed)."""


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
                        help="access token browsers must enter (default: none on 127.0.0.1, generated and printed otherwise)")


def serve(workspace, host: str, port: int, token: str | None) -> int:
    """Start the review server for ``workspace`` and run until interrupted."""
    from annotations.errors import BadInputError
    from app.ui.server import ReviewApp, access_token, is_loopback

    if not 0 <= port <= 65535:
        raise BadInputError(f"port must be in 0..65535 (0: any free port), got {port}", "--port")
    token, generated = access_token(host, token)
    if not is_loopback(host):
        print(f"tiptrack: warning: serving on {host}, reachable from other machines; "
              f"browsers must enter the access token first", file=sys.stderr)
    app = ReviewApp(workspace, host=host, port=port, token=token)
    print(f"tiptrack review UI: {app.url}", flush=True)
    if token is not None:
        print(f"access token{' (generated)' if generated else ''}: {token}", flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        app.stop()
    return 0


def run(args: argparse.Namespace) -> int:
    return serve(args.workspace, args.host, args.port, args.token)
