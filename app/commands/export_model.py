"""``tiptrack export-model``: the Siamese network as ONNX graphs."""

from __future__ import annotations

import argparse

NAME = "export-model"
HELP = "export the Siamese network to ONNX (a template graph and a tracking graph)"
DESCRIPTION = """Export the Siamese network to ONNX, checked against PyTorch with onnxruntime.

Writes FILE (the tracking graph: inputs template_features and search, outputs cls, ctr,
offset and size maps) and FILE's sibling <stem>.template.onnx (input template, output
template_features: run once per target). Crops are grey float (1, 1, N, N) normalised as
(pixel - 128) / 64; see tracker/models/onnx_export.py for the layout. The graphs are the
network alone: the runtime tracker also tracks each crop mirrored left-right, with the mirrored
template, and averages the maps flipped back (tracker/models/mirror.py gives the alignment).
"""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--onnx", required=True, metavar="FILE", help="the tracking graph's file (e.g. tracker.onnx)")
    parser.add_argument("--weights", default=None, metavar="W", help="weights file (default: the shipped weights)")
    parser.add_argument("--search-size", type=int, default=96, metavar="PX",
                        help="search crop size of the tracking graph (default 96, the runtime tracker's)")
    parser.add_argument("--opset", type=int, default=17, help="ONNX opset (default 17)")
    parser.add_argument("--no-verify", action="store_true", help="skip the onnxruntime comparison")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from annotations.errors import BadInputError
    from tracker.models.onnx_export import TOLERANCE, export_onnx, verify
    from tracker.models.weights import load_weights

    target = Path(args.onnx)
    if args.search_size < 32 or args.search_size % 8:
        raise BadInputError(f"search size must be a multiple of 8 and at least 32, got {args.search_size}", "--search-size")
    if not target.parent.is_dir():
        raise BadInputError("folder does not exist", str(target.parent))
    if target.is_dir():
        raise BadInputError("is a folder; give the graph's file name", str(target))
    loaded = load_weights(args.weights)
    try:
        template_file, track_file = export_onnx(loaded.network, target, args.opset, args.search_size)
    except ValueError as exc:
        raise BadInputError(str(exc), args.weights or "weights") from None
    print(f"template graph: {template_file}")
    print(f"tracking graph: {track_file}")
    if not args.no_verify:
        difference = verify(loaded.network, track_file)
        print(f"max |onnxruntime - torch| = {difference:.2e} (tolerance {TOLERANCE:.0e})")
        if difference > TOLERANCE:
            raise BadInputError(f"ONNX outputs differ from PyTorch by {difference:.2e}", str(track_file))
    return 0
