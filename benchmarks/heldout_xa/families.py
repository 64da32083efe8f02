"""The named axes ("families") along which held-out runs vary, and how a run's values are drawn.

Every run records one value per family in its ground truth, so that results can be split by
any of them. ``--family NAME=VALUE`` pins a family for a whole set; ``NAME=V1,V2`` draws among
those values only. A few families are balanced over a set (each value appears about equally
often) rather than drawn independently per run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from annotations.errors import BadInputError

FAMILIES: dict[str, tuple[str, ...]] = {
    # what the annotators box, and what else lies in the field
    "target": ("coil_tip", "catheter_end", "balloon_marker", "stent_end", "microcatheter_tip"),
    "tree": ("left", "right"),
    "view": ("lao_cranial", "lao_caudal", "rao_cranial", "rao_caudal", "ap_cranial"),
    "lookalikes": ("sparse", "crowded", "other_wire", "sternal_wires", "ecg", "clips", "second_catheter",
                   "pacing_lead"),
    "crossing": ("no", "yes"),
    "background": ("heart", "lung", "spine", "diaphragm", "ribs"),
    # contrast and acquisition mode
    "mode": ("cine", "fluoro", "dsa"),
    "contrast": ("none", "partial", "dense"),
    "bolus": ("none", "wash_in", "wash_out", "in_out", "steady"),
    # motion and timing
    "motion": ("slow", "typical", "fast"),
    "heart_rate": ("60-80", "80-100", "100-120"),
    "fps": ("7.5", "10", "15", "30"),
    "exit": ("stays", "leaves"),
    "spacing": ("fine", "medium", "coarse"),
    # detector, dose and display
    "field": ("ii_circle", "flat_panel", "collimated"),
    "vignetting": ("none", "mild", "strong"),
    "dose": ("low", "high"),
    "electronic_noise": ("low", "high"),
    "blur": ("sharp", "soft"),
    "lag": ("none", "light", "heavy"),
    "mapping": ("log", "linear"),
    "gamma": ("low", "unit", "high"),
    "saturation": ("none", "mild", "strong"),
    "bits": ("8", "10", "12", "16"),
    "photometric": ("MONOCHROME2", "MONOCHROME1"),
    "compression": ("none", "rle", "jpeg", "j2k"),
    "text": ("none", "burnt_in"),
}

# Spread evenly over a set instead of drawn per run: the splits a benchmark reads first.
BALANCED = ("target", "mode", "contrast", "bits")

LOOKALIKE_KINDS = ("other_wire", "sternal_wires", "ecg", "clips", "second_catheter", "pacing_lead")

# Lossy JPEG baseline holds 8 bits; JPEG 2000 is used for the deeper stored data.
_COMPRESSION_BITS = {"jpeg": {"8"}, "j2k": {"10", "12", "16"}, "none": set(FAMILIES["bits"]),
                     "rle": set(FAMILIES["bits"])}


@dataclass(frozen=True)
class Pins:
    """The values each family may take in a set (all values where not pinned)."""

    allowed: dict[str, tuple[str, ...]]

    @classmethod
    def parse(cls, items: list[str] | None) -> "Pins":
        allowed: dict[str, tuple[str, ...]] = {}
        for item in items or []:
            name, sep, values = item.partition("=")
            name = name.strip()
            if not sep or not values.strip():
                raise BadInputError(f"expected NAME=VALUE[,VALUE...], got {item!r}", "--family")
            if name not in FAMILIES:
                raise BadInputError(f"unknown family {name!r}; families: {', '.join(FAMILIES)}", "--family")
            chosen = tuple(dict.fromkeys(v.strip() for v in values.split(",") if v.strip()))
            unknown = [v for v in chosen if v not in FAMILIES[name]]
            if unknown:
                raise BadInputError(f"unknown value(s) {', '.join(unknown)} for family {name}; choose from "
                                    f"{', '.join(FAMILIES[name])}", "--family")
            if name in allowed:
                raise BadInputError(f"family {name} pinned twice", "--family")
            allowed[name] = chosen
        pins = cls(allowed)
        pins._check_consistent()
        return pins

    def values(self, name: str) -> tuple[str, ...]:
        return self.allowed.get(name, FAMILIES[name])

    def as_dict(self) -> dict[str, list[str]]:
        return {name: list(values) for name, values in self.allowed.items()}

    def _check_consistent(self) -> None:
        contrast, bolus = self.values("contrast"), self.values("bolus")
        if "none" not in contrast and bolus == ("none",):
            raise BadInputError("bolus=none needs contrast=none", "--family")
        if contrast == ("none",) and "none" not in bolus:
            raise BadInputError("contrast=none needs bolus=none", "--family")
        if not any(_COMPRESSION_BITS[c] & set(self.values("bits")) for c in self.values("compression")):
            raise BadInputError("compression jpeg holds 8 bits only and j2k 10-16 bits: no pinned compression fits "
                                "the pinned bits", "--family")


def balanced_assignments(pins: Pins, runs: int, rng: np.random.Generator) -> list[dict[str, str]]:
    """Per run, the values of the balanced families: each allowed value about runs/len times."""
    columns = {}
    for name in BALANCED:
        values = list(pins.values(name))
        if name == "bits":  # only depths that one of the allowed compressions can hold
            values = [v for v in values if any(v in _COMPRESSION_BITS[c] for c in pins.values("compression"))]
        repeated = (values * (runs // len(values) + 1))[:runs]
        columns[name] = [repeated[i] for i in rng.permutation(runs)]
    return [{name: columns[name][i] for name in BALANCED} for i in range(runs)]


def draw_families(rng: np.random.Generator, pins: Pins, preset: dict[str, str] | None = None) -> dict[str, str]:
    """One run's value for every family: ``preset`` first, then pinned choices, drawn uniformly."""
    preset = preset or {}
    chosen: dict[str, str] = {}
    for name in FAMILIES:
        if name in preset:
            chosen[name] = preset[name]
            continue
        values = list(pins.values(name))
        if name == "bolus":
            values = ["none"] if chosen["contrast"] == "none" else [v for v in values if v != "none"] or ["steady"]
        elif name == "compression":
            values = [v for v in values if chosen["bits"] in _COMPRESSION_BITS[v]] or ["none"]
        chosen[name] = str(values[int(rng.integers(len(values)))])
    if chosen["contrast"] == "none":
        chosen["bolus"] = "none"
    return chosen


def check_families(families: dict[str, str]) -> dict[str, str]:
    """A complete, consistent family dict (as a regenerated run is given it)."""
    missing = [name for name in FAMILIES if name not in families]
    if missing:
        raise BadInputError(f"missing families: {', '.join(missing)}", "families")
    for name, value in families.items():
        if name in FAMILIES and value not in FAMILIES[name]:
            raise BadInputError(f"unknown value {value!r} for family {name}", "families")
    if (families["contrast"] == "none") != (families["bolus"] == "none"):
        raise BadInputError("contrast=none goes with bolus=none and only with it", "families")
    if families["bits"] not in _COMPRESSION_BITS[families["compression"]]:
        raise BadInputError(f"compression {families['compression']} cannot hold {families['bits']} bits", "families")
    return {name: families[name] for name in FAMILIES}
