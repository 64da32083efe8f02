"""``tiptrack demo [--port 8080] [--workspace DIR]`` (cli-contract.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.commands.serve import add_server_arguments, serve

NAME = "demo"
HELP = "build (once) a demo workspace of synthetic runs with two simulated annotators and serve it"
DESCRIPTION = """\
Build a demo workspace of synthetic X-ray runs (made-up patients, two simulated
annotators who mostly agree and sometimes do not) the first time, then serve it like
`tiptrack serve`. The runs take the target devices in turn: a guidewire's coil tip, a
guiding catheter's end, a balloon's and a stent's marker, a microcatheter's tip. A second
run reuses the workspace and every decision made in it. Its one reviewer (named after the
login name) signs in with the link printed at each start."""

DEMO_CASES = 5  # one run per target device
DEMO_FRAMES = 60
DEMO_SEED = 7


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workspace", metavar="DIR", default="demo-workspace",
                        help="where the demo workspace is built and kept (default ./demo-workspace)")
    parser.add_argument("--cases", type=int, default=DEMO_CASES, help=f"synthetic cases to build (default {DEMO_CASES})")
    parser.add_argument("--frames", type=int, default=DEMO_FRAMES, help=f"frames per case (default {DEMO_FRAMES})")
    add_server_arguments(parser)


def build_demo_workspace(folder, *, cases: int = DEMO_CASES, frames: int = DEMO_FRAMES, seed: int = DEMO_SEED,
                         size: int = 512) -> Path:
    """Synthetic cases imported into a workspace at ``folder``; an existing demo workspace is kept as it is."""
    from annotations.store import Workspace
    from annotations.synthetic import generate_dataset

    folder = Path(folder)
    database = folder / "tiptrack.sqlite"
    if database.exists():
        with Workspace.open(folder) as workspace:
            if workspace.cases():
                return folder
    sources = folder / "sources"
    index = generate_dataset(sources, cases=cases, frames=frames, seed=seed, size=size)
    with Workspace.open(folder, create=True) as workspace:
        for entry in index["cases"]:
            case_dir = sources / entry["path"]
            workspace.import_case(case_dir.name, case_dir / "run.dcm", case_dir / "annotator_a", case_dir / "annotator_b",
                                  imported_by="tiptrack demo")
    return folder


def run(args: argparse.Namespace) -> int:
    folder = Path(args.workspace)
    if folder.exists() and not folder.is_dir():
        from annotations.errors import BadInputError

        raise BadInputError("the demo workspace path exists and is not a folder", str(folder))
    fresh = not (folder / "tiptrack.sqlite").exists()
    if fresh:
        print(f"building the demo workspace in {folder} ({args.cases} synthetic cases x {args.frames} frames)...", flush=True)
    build_demo_workspace(folder, cases=args.cases, frames=args.frames)
    if not fresh:
        print(f"reusing the demo workspace in {folder}", flush=True)
    return serve(folder, args.host, args.port, args.token, args.allow_origin)
