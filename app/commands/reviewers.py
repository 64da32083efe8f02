"""``tiptrack reviewers add|list|remove|new-secret WORKSPACE``: the people who may review a workspace."""

from __future__ import annotations

import argparse
import json
import sys

NAME = "reviewers"
HELP = "the workspace's roster: who may sign in to the review UI, in which roles"
DESCRIPTION = """\
Manage the reviewers of WORKSPACE. Each has a name, roles and a personal sign-in key:

  --reviewer          a second reader: decides frames with one reading or none
  --adjudicator       decides any frame, disagreements and agreed labels included
  --annotator-a CASE  the person behind reading A of CASE (repeatable); likewise --annotator-b

Nobody decides a frame they read, except by taking the other reader's box. The key is
printed once, by add and new-secret, with a sign-in link; only its hash is stored. Names
compare as one person when they differ only in case, spacing, invisible characters or
look-alike letters, and such a second name is refused. See docs/security.md."""

DEFAULT_URL = "http://127.0.0.1:8080/"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", parser_class=type(parser),
                                    help="add, list, remove or new-secret (each has --help)")
    actions.required = True
    add = actions.add_parser("add", help="add a reviewer and print their sign-in key (once)")
    add.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (created if needed)")
    add.add_argument("name", metavar="NAME", help="the reviewer's name, as decisions will carry it (at most 64 characters)")
    add.add_argument("--reviewer", action="store_true", help="may decide frames with one reading or none")
    add.add_argument("--adjudicator", action="store_true", help="may decide any frame")
    add.add_argument("--annotator-a", metavar="CASE", action="append", default=[], help="reads A of CASE (repeatable)")
    add.add_argument("--annotator-b", metavar="CASE", action="append", default=[], help="reads B of CASE (repeatable)")
    add.add_argument("--url", default=DEFAULT_URL, help=f"the review UI's address for the printed link (default {DEFAULT_URL})")
    listing = actions.add_parser("list", help="list the reviewers and their roles")
    listing.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    listing.add_argument("--json", action="store_true", help="as JSON")
    remove = actions.add_parser("remove", help="take a reviewer off the roster (their decisions stay)")
    remove.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    remove.add_argument("name", metavar="NAME", help="the reviewer's name")
    renew = actions.add_parser("new-secret", help="give a reviewer a new sign-in key (the old one stops working)")
    renew.add_argument("workspace", metavar="WORKSPACE", help="workspace folder (holds tiptrack.sqlite)")
    renew.add_argument("name", metavar="NAME", help="the reviewer's name")
    renew.add_argument("--url", default=DEFAULT_URL, help=f"the review UI's address for the printed link (default {DEFAULT_URL})")


def print_key(name: str, secret: str, url: str) -> None:
    from app.ui.sign_in import sign_in_link

    print(f"sign-in key of {name} (shown once; give it to {name} only): {secret}")
    print(f"sign-in link: {sign_in_link(url, key=secret)}")


def run(args: argparse.Namespace) -> int:
    from annotations.errors import printable
    from annotations.roster import make_roles
    from annotations.store import Workspace

    if args.action == "add":
        roles = make_roles(reviewer=args.reviewer, adjudicator=args.adjudicator, annotator_a=args.annotator_a,
                           annotator_b=args.annotator_b)
        with Workspace.open(args.workspace, create=True) as workspace:
            cases = {case.name for case in workspace.cases()}
            reviewer, secret = workspace.add_reviewer(args.name, roles)
        for role in reviewer.roles:
            if role.case and role.case not in cases:
                print(f"tiptrack: warning: no case named {printable(role.case)!r} yet; the role applies once it is "
                      "imported", file=sys.stderr)
        print(f"added {printable(reviewer.name)} ({reviewer.describe_roles()}) to {args.workspace}")
        print_key(printable(reviewer.name), secret, args.url)
        return 0
    with Workspace.open(args.workspace) as workspace:
        if args.action == "list":
            reviewers = workspace.reviewers()
            if args.json:
                print(json.dumps([{"name": r.name, "roles": [{"role": o.role, "case": o.case or None} for o in r.roles]}
                                  for r in reviewers], ensure_ascii=False, indent=2))
            elif not reviewers:
                print("no reviewers yet: tiptrack reviewers add WORKSPACE NAME --reviewer (or --adjudicator, ...)")
            for reviewer in [] if args.json else reviewers:
                print(f"{printable(reviewer.name)}: {reviewer.describe_roles()}")
        elif args.action == "remove":
            reviewer = workspace.remove_reviewer(args.name)
            print(f"removed {printable(reviewer.name)}; their decisions stay, under their name")
        else:
            reviewer, secret = workspace.replace_secret(args.name)
            print(f"new sign-in key for {printable(reviewer.name)}; the old one no longer works")
            print_key(printable(reviewer.name), secret, args.url)
    return 0
