"""``tiptrack`` entry point.

Each sub-command is a module in ``app/commands`` exposing ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``. Bad input surfaces as a
``TiptrackError`` and becomes one line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from annotations.errors import TiptrackError

PROG = "tiptrack"


class _Parser(argparse.ArgumentParser):
    """argparse, with usage errors in the contract's one-line form."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{PROG}: error: {message} (command line)\n")


def _command_modules():
    import app.commands as package

    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"app.commands.{info.name}")
        if hasattr(module, "NAME") and hasattr(module, "run"):
            yield module


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Guidewire-tip datasets from X-ray angiography runs: load, reconcile two "
        "annotators, track, review in the browser, export.",
    )
    from app import __version__

    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in _command_modules():
        command = sub.add_parser(
            module.NAME,
            help=module.HELP,
            description=getattr(module, "DESCRIPTION", module.HELP),
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(command)
        command.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        print(f"{PROG}: error: no command given (command line)", file=sys.stderr)
        return 2
    try:
        return int(args._run(args) or 0)
    except TiptrackError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
