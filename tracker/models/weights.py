"""Loading a weights file: the network, its config and the runtime's calibration.

A weights file (``tracker/weights/default.pt``) is a torch-saved dict: ``format``,
``config`` (Config.to_dict()), ``state_dict`` (fp16 or fp32) and optionally
``calibration`` (Platt parameters fitted on held-out data) and ``history``.
Training checkpoints (``checkpoint_last.pt``) load too.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import torch

from annotations.errors import BadInputError
from tracker.models.config import Config
from tracker.models.siamese import SiameseNet, build_model

DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "default.pt"


@dataclass
class LoadedWeights:
    network: SiameseNet
    config: Config
    sha256: str
    calibration: dict | None
    path: Path


def load_weights(path: str | Path | None = None, device: str | torch.device = "cpu") -> LoadedWeights:
    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not path.is_file():
        raise BadInputError("weights file not found", str(path))
    data = path.read_bytes()
    try:
        import io
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a file that is not a checkpoint
        raise BadInputError(f"not a tiptrack weights file ({type(exc).__name__})", str(path)) from None
    if not isinstance(state, dict) or "config" not in state or not ({"state_dict", "model"} & set(state)):
        raise BadInputError("not a tiptrack weights file (no config and state_dict)", str(path))
    try:
        config = Config.from_dict(state["config"])
    except (KeyError, ValueError) as exc:
        raise BadInputError(f"weights file has an invalid config: {exc}", str(path)) from None
    network = build_model(config.model)
    weights = state.get("state_dict", state.get("model"))
    network.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in weights.items()})
    network.to(device).eval()
    return LoadedWeights(network, config, hashlib.sha256(data).hexdigest(), state.get("calibration"), path)
