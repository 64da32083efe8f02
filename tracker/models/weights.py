"""Loading a weights file: the network, its config and the runtime's calibration.

A weights file (``tracker/weights/default.pt``) is a torch-saved dict: ``format``,
``config`` (Config.to_dict()), ``state_dict`` (fp16 or fp32) and optionally
``calibration`` (the confidence fit: tracker/runtime.py weighs its features), ``settings`` (the runtime's
TrackerSettings the calibration was fitted under) and ``history``.
An average of networks (``save_average``) is one network's file. Training checkpoints
(``checkpoint_last.pt``) load too.
"""

from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass
from pathlib import Path

import torch

from annotations.atomic import write_bytes_atomic
from annotations.errors import BadInputError
from tracker.models.config import Config
from tracker.models.siamese import SiameseNet, build_model
from tracker.settings import TrackerSettings

DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "weights" / "default.pt"
FORMAT = "tiptrack-siamese-1"  # one network's weights file (tracker.training.trainer.save_weights)


@dataclass
class LoadedWeights:
    network: SiameseNet
    config: Config
    sha256: str
    calibration: dict | None
    path: Path
    settings: TrackerSettings  # the run-time settings the calibration was fitted under


def load_weights(path: str | Path | None = None, device: str | torch.device = "cpu") -> LoadedWeights:
    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    if not path.is_file():
        raise BadInputError("weights file not found", str(path))
    data = path.read_bytes()
    try:
        state = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a file that is not a checkpoint
        raise BadInputError(f"not a tiptrack weights file ({type(exc).__name__})", str(path)) from None
    if not isinstance(state, dict) or "config" not in state or not ({"state_dict", "model"} & set(state)):
        raise BadInputError("not a tiptrack weights file (no config and state_dict)", str(path))
    try:
        config = Config.from_dict(state["config"])
    except (KeyError, ValueError) as exc:
        raise BadInputError(f"weights file has an invalid config: {exc}", str(path)) from None
    network = _network(config, state.get("state_dict", state.get("model")), path)
    network.to(device).eval()
    try:
        settings = TrackerSettings.from_dict(state.get("settings"), f"{path}")
    except (KeyError, ValueError) as exc:
        raise BadInputError(f"weights file has invalid tracker settings: {exc.args[0]}", str(path)) from None
    return LoadedWeights(network, config, hashlib.sha256(data).hexdigest(), state.get("calibration"), path, settings)


def _network(config: Config, weights: dict, path: Path) -> SiameseNet:
    network = build_model(config.model)
    try:
        network.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in weights.items()})
    except (AttributeError, RuntimeError) as exc:  # not a dict, or tensors of another model
        raise BadInputError(f"weights do not fit the file's config ({type(exc).__name__})", str(path)) from None
    return network


def save_average(path: str | Path, members: list[str | Path]) -> bytes:
    """One network whose every weight is the mean of ``members``' (weights files of one model
    config); returns the file's bytes. Meant for fine-tunes of one network (a "weight soup"): they
    stay near the weights they started from, so their mean is a network too, and it loses the
    tip less often than each while costing one network a frame.
    The mean is taken in fp32 and stored like the members (fp16 as trained). BatchNorm's running
    statistics are averaged like the weights; integer counters are the first member's."""
    config, weights = _members(members)
    mean = {name: (sum(w[name].float() for w in weights) / len(weights)).to(first.dtype)
            if first.is_floating_point() else first
            for name, first in weights[0].items()}
    return _write(path, {"format": FORMAT, "config": config, "state_dict": mean})


def _members(members: list[str | Path]) -> tuple[dict, list[dict]]:
    """The config and the state dicts of weights files of one model config (refused otherwise)."""
    states = [torch.load(member, map_location="cpu", weights_only=True) for member in members]
    configs = [Config.from_dict(state["config"]) for state in states]
    if any(config.model != configs[0].model for config in configs[1:]):
        raise BadInputError("the members' model configs differ", ", ".join(str(m) for m in members))
    return states[0]["config"], [state.get("state_dict", state.get("model")) for state in states]


def _write(path: str | Path, state: dict) -> bytes:
    buffer = io.BytesIO()
    torch.save(state, buffer)
    write_bytes_atomic(Path(path), buffer.getvalue())
    return buffer.getvalue()
