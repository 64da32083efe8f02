"""Pick a tracker by name (pysot's registry-plus-builder pattern).

Entries are ``module:factory`` strings so that asking for ``ncc`` does not import
torch, and asking for ``siamese`` does not import OpenCV's contrib trackers.
Each factory takes ``weights`` and ``device`` keywords (ignored where meaningless).
The baselines come wrapped in ``AtWorkingScale``: their lengths (the NCC search radius) are
set for 512 px frames, as the Siamese tracker's are.
"""

from __future__ import annotations

import importlib

from annotations.errors import BadInputError
from tracker.base import AtWorkingScale, Tracker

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
    tracker = factory(weights=weights, device=device)
    # Every tracker sees frames larger than 512 px shrunk to 512, as the Siamese one does itself.
    return tracker if name == "siamese" else AtWorkingScale(tracker)
