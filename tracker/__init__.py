"""The Siamese tip tracker, its training, the classical baselines and the benchmark.

Works on numpy frames and boxes only: never imports the store, the UI or an exporter.
"""

from tracker.base import Tracker
from tracker.builder import TRACKER_NAMES, build_tracker

__all__ = ["Tracker", "TRACKER_NAMES", "build_tracker"]
