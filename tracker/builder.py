"""Pick a tracker by name (pysot's registry-plus-builder pattern).

Entries are ``module:factory`` strings so that asking for ``ncc`` does not import
torch, and asking for ``siamese`` does not import OpenCV's contrib trackers.
Each factory takes ``weights`` and ``device`` keywords (ignored where meaningless).
"""

from __future__ import annotations

import importlib

from annotations.errors import BadInputError
from tracker.base import Tracker

_REGISTRY: dict[str, str] = {
    "siamese": "tracker.runtime:SiameseTracker",
    "csrt": "tracker.baselines.opencv:CSRTTracker",
    "kcf": "tracker.baselines.opencv:KCFTracker",
    "mil": "tracker.baselines.opencv:MILTracker",
    "ncc": "tracker.baselines.ncc:NCCTracker",
    "ncc+kalman": "tracker.baselines.filtered:KalmanNCCTracker",
    "ncc+ekf": "tracker.baselines.filtered:EKFNCCTracker",
    "ncc+ukf": "tracker.baselines.filtered:UKFNCCTracker",
    "ncc+particle": "tracker.baselines.filtered:ParticleNCCTracker",
}

TRACKER_NAMES: tuple[str, ...] = tuple(_REGISTRY)


def build_tracker(name: str, weights: str | None = None, device: str = "cpu") -> Tracker:
    if name not in _REGISTRY:
        raise BadInputError(f"unknown tracker {name!r}; choose one of {', '.join(TRACKER_NAMES)}", "--tracker")
    module_name, factory_name = _REGISTRY[name].split(":")
    factory = getattr(importlib.import_module(module_name), factory_name)
    return factory(weights=weights, device=device)
