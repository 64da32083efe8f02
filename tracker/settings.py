"""The Siamese tracker's run-time settings, in one place.

They are saved in the weights file beside the confidence that was fitted under them, and the
runtime loads them from there: a default changed here applies to weights released after the
change, never silently to a shipped calibration. A field a weights file lacks takes the default
below; an unknown field in a file or an override is an error.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

from tracker.models.config import convert_value


@dataclass(frozen=True)
class TrackerSettings:
    search_size: int = 96  # px crop around the prediction: the training crop, +-40 px of motion
    window_influence: float = 0.5  # weight of the cosine window centred on the prediction
    velocity_gain: float = 0.5  # share of the last step added to the prediction
    context_size: int | None = 64  # px around the last position matched in the new frame (NCC): the
    # heart moves the device and its surroundings together. None: the velocity prediction alone
    context_reach: int = 32  # px the surroundings may move in one frame
    context_min_score: float = 0.5  # a weaker match leaves the velocity prediction
    lost_score: float = 0.12  # a peak under this raw score: the target is lost
    max_jump_px: float = 30.0  # farther than this from the prediction a peak needs jump_score
    jump_score: float = 0.97
    jump_growth_px: float = 5.0  # reach added per lost frame
    redetect_after: int = 2  # lost frames before the wider scan
    redetect_size: int = 256  # px the 3 x 3 scan of search crops spans
    redetect_crops: int = 9  # crops of the scan searched per lost frame: its centre and the ring's in turn
    # (9: the whole scan, as weights files without this field were fitted under; the shipped network uses 3)
    redetect_score: float = 0.6  # a lost target is taken back at this score
    lost_jump_score: float = 0.9  # ... or beyond the reach at this one
    mirror_average: bool = True  # each crop is searched as it is and mirrored, the maps averaged
    case_weight: float = 0.0  # share of the score map weighed by the case's own filter (tracker/case_filter.py)
    memory_weight: float = 0.5  # share of the remembered templates (trusted frames) in the template
    working_size: int | None = 512  # px; larger frames are tracked shrunk to it, lengths above are in it
    refine_size: int | None = 64  # px crop of the native frame the answer is refined in (None: not)
    refine_near_px: float = 6.0
    refine_min_score: float = 0.5

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any] | None, where: str = "settings") -> "TrackerSettings":
        return cls().merged(values or {}, where)

    def merged(self, values: Mapping[str, Any], where: str = "settings") -> "TrackerSettings":
        """These settings with ``values`` (text from a command line, or values) set; unknown keys raise."""
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for key, value in values.items():
            if key not in fields:
                raise KeyError(f"unknown tracker setting {key!r} in {where}")
            current = getattr(self, key)
            if isinstance(value, str) and value.lower() == "none":
                changes[key] = None
            elif value is None or current is None:
                changes[key] = None if value is None else _from_text(value, fields[key].type, key)
            else:
                changes[key] = convert_value(value, type(current), key)
        return dataclasses.replace(self, **changes)


def _from_text(value: Any, annotation: str, key: str) -> Any:
    """A value for a field whose current value is None: its type from the annotation."""
    kind = int if annotation.startswith("int") else float if annotation.startswith("float") else str
    return convert_value(value, kind, key)
