"""The generator's families: the categorical choices a run is drawn under.

Each family (the target device, the contrast, the detector's bit depth, ...) names a few
values with their shares. Every run draws one value per family, each family from its own
random stream keyed by the family's name, so pinning one family leaves the others' draws
as they were. A family can be pinned to one value, restricted to several, or have values
excluded, which is how whole families are held out of training and measured on:

    generate_case(seed, families={"target": "balloon_marker"})
    generate_case(seed, families={"target": ("balloon_marker", "stent_marker")})
    generate_case(seed, families={"target": excluding("wire_tip")})

On the command line the same choices read ``target=balloon_marker``,
``target=balloon_marker,stent_marker`` and ``target!=wire_tip`` (``parse_family_choice``).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Mapping

import numpy as np


@dataclass(frozen=True)
class Family:
    name: str
    values: tuple[str, ...]
    shares: tuple[float, ...]  # how often each value is drawn when nothing is pinned
    about: str

    def __post_init__(self):
        if len(self.values) != len(self.shares) or abs(sum(self.shares) - 1.0) > 1e-9:
            raise ValueError(f"family {self.name}: one share per value, summing to 1")


@dataclass(frozen=True)
class Excluded:
    """A family choice that draws among every value but these."""

    values: frozenset[str]


def excluding(*values: str) -> Excluded:
    return Excluded(frozenset(values))


FAMILIES: dict[str, Family] = {family.name: family for family in (
    Family("target", ("wire_tip", "catheter_end", "balloon_marker", "stent_marker", "microcatheter_tip"),
           (0.3, 0.2, 0.2, 0.12, 0.18), "the device end the annotators box"),
    Family("look", ("dsa", "fluoro"), (0.35, 0.65), "subtracted (DSA, roadmap) or unsubtracted fluoroscopy"),
    Family("contrast", ("none", "partial", "dense"), (0.2, 0.35, 0.45),
           "no injection, a thin or short bolus, or a dense bolus filling the tree around the target"),
    Family("clutter", ("none", "sparse", "busy"), (0.3, 0.4, 0.3),
           "sternal wires, ECG electrodes, surgical clips, a second wire, bone edges"),
    Family("field", ("circle", "collimated", "open"), (0.4, 0.4, 0.2),
           "image-intensifier circle, collimator shutters, or the open detector"),
    Family("detector", ("8bit", "10bit", "12bit", "16bit"), (0.3, 0.25, 0.25, 0.2),
           "bits the detector stores before the VOI window"),
    Family("window", ("matched", "narrow", "wide"), (0.5, 0.25, 0.25),
           "VOI window against the content: matched, narrow (clips both ends), wide (few grey levels)"),
    Family("tone", ("log", "gamma", "saturated"), (0.4, 0.4, 0.2),
           "the system's tone curve: plain log, a gamma of 0.5-1.8, or clipping at either end"),
    Family("dose", ("low", "normal", "high"), (0.25, 0.5, 0.25), "photons per pixel, with electronic noise"),
    Family("lag", ("none", "recursive"), (0.55, 0.45), "recursive temporal filtering (ghosts of moving devices)"),
    Family("compression", ("none", "jpeg"), (0.6, 0.4), "JPEG export at quality 50-95"),
    Family("frame_rate", ("7.5", "10", "12.5", "15", "25", "30"), (0.08, 0.1, 0.12, 0.4, 0.12, 0.18),
           "frames per second"),
    Family("motion", ("calm", "typical", "strong"), (0.25, 0.5, 0.25), "amplitude of cardiac and respiratory motion"),
    Family("pan", ("none", "pan"), (0.85, 0.15), "the table moves during the run: the target may leave the field"),
    Family("polarity", ("monochrome2", "monochrome1"), (0.75, 0.25),
           "how the DICOM stores grey levels (frames are dense-is-dark either way)"),
)}

FamilyChoice = str | tuple[str, ...] | list[str] | frozenset[str] | set[str] | Excluded


def allowed_values(name: str, choice: FamilyChoice | None) -> tuple[str, ...]:
    """The values of family ``name`` that ``choice`` lets a run draw, in the family's order."""
    if name not in FAMILIES:
        raise ValueError(f"unknown family {name!r}; families are {', '.join(FAMILIES)}")
    family = FAMILIES[name]
    if choice is None:
        return family.values
    named = choice.values if isinstance(choice, Excluded) else {choice} if isinstance(choice, str) else set(choice)
    unknown = sorted(set(named) - set(family.values))
    if unknown:
        raise ValueError(f"family {name} has no value {', '.join(map(repr, unknown))}; "
                         f"its values are {', '.join(family.values)}")
    allowed = tuple(v for v in family.values if (v not in named) == isinstance(choice, Excluded))
    if not allowed:
        raise ValueError(f"family {name}: the choice {choice!r} leaves no value to draw")
    return allowed


def check_choices(choices: Mapping[str, FamilyChoice] | None) -> dict[str, tuple[str, ...]]:
    """Every family's allowed values under ``choices``; unknown names and values raise ValueError."""
    choices = dict(choices or {})
    for name in choices:
        if name not in FAMILIES:
            raise ValueError(f"unknown family {name!r}; families are {', '.join(FAMILIES)}")
    return {name: allowed_values(name, choices.get(name)) for name in FAMILIES}


def family_stream(seed: int, name: str) -> np.random.Generator:
    """The family's own stream: keyed by its name, so adding a family reshuffles no other."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0xFA, zlib.crc32(name.encode())]))


def draw_families(seed: int, choices: Mapping[str, FamilyChoice] | None = None) -> dict[str, str]:
    """One value per family for the run ``seed``.

    Each family draws one uniform number from its stream whatever it is pinned to, and maps it
    onto the allowed values by their shares: a restricted family picks among what is left, and
    the other families are unchanged by any pin.
    """
    drawn = {}
    for name, allowed in check_choices(choices).items():
        family = FAMILIES[name]
        u = family_stream(seed, name).uniform()
        shares = np.array([family.shares[family.values.index(v)] for v in allowed])
        cumulative = np.cumsum(shares / shares.sum())
        drawn[name] = allowed[min(int(np.searchsorted(cumulative, u, side="right")), len(allowed) - 1)]
    return drawn


def parse_family_choice(text: str) -> tuple[str, FamilyChoice]:
    """``name=value``, ``name=v1,v2`` or ``name!=v1,v2`` -> (name, choice); ValueError if malformed."""
    excluded = "!=" in text
    name, separator, values = text.partition("!=" if excluded else "=")
    name, values = name.strip(), tuple(v.strip() for v in values.split(",") if v.strip())
    if not separator or not name or not values:
        raise ValueError(f"a family choice reads NAME=VALUE[,VALUE] or NAME!=VALUE[,VALUE], got {text!r}")
    choice: FamilyChoice = excluding(*values) if excluded else values[0] if len(values) == 1 else values
    allowed_values(name, choice)
    return name, choice


def merge_choices(pairs: list[tuple[str, FamilyChoice]]) -> dict[str, FamilyChoice]:
    """Choices from the command line, one family at most once."""
    merged: dict[str, FamilyChoice] = {}
    for name, choice in pairs:
        if name in merged:
            raise ValueError(f"family {name} is chosen twice")
        merged[name] = choice
    return merged


def describe_choice(choice: FamilyChoice) -> str | list[str]:
    """A choice as JSON can hold it: a value, a list of values, or "!=" and the excluded ones."""
    if isinstance(choice, Excluded):
        return "!=" + ",".join(sorted(choice.values))
    return choice if isinstance(choice, str) else sorted(choice)
