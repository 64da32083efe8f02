"""Train/validation/test splits by patient, seeded: no patient in two splits."""

from __future__ import annotations

import random
from typing import Sequence

from annotations.errors import BadInputError

SPLITS = ("train", "val", "test")


def parse_split_argument(text: str) -> tuple[float, float, float]:
    """``TRAIN,VAL,TEST`` as given on the command line, e.g. ``0.7,0.15,0.15``."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise BadInputError(f"expected TRAIN,VAL,TEST fractions such as 0.7,0.15,0.15, got {text!r}", "--split") from None
    if len(values) != 3:
        raise BadInputError(f"expected three fractions TRAIN,VAL,TEST, got {text!r}", "--split")
    return values  # type: ignore[return-value]


def assign_splits(groups: dict[str, str], fractions: Sequence[float], seed: int) -> dict[str, str]:
    """Split cases by patient: ``groups`` maps case name -> patient key; all cases of one
    patient land in the same split. Deterministic for a seed (order of input irrelevant).

    Group counts per split follow the fractions by largest remainder; when there are at
    least as many patients as splits with a positive fraction, each such split gets one.
    """
    patients = sorted(set(groups.values()))
    random.Random(seed).shuffle(patients)
    counts = _split_counts(len(patients), fractions)
    split_of_patient: dict[str, str] = {}
    start = 0
    for split, count in zip(SPLITS, counts):
        for patient in patients[start : start + count]:
            split_of_patient[patient] = split
        start += count
    return {case: split_of_patient[patient] for case, patient in groups.items()}


def _split_counts(total: int, fractions: Sequence[float]) -> list[int]:
    exact = [total * f for f in fractions]
    counts = [int(e) for e in exact]
    by_remainder = sorted(range(len(exact)), key=lambda i: (exact[i] - counts[i], -i), reverse=True)
    for i in by_remainder[: total - sum(counts)]:
        counts[i] += 1
    wanted = [i for i, f in enumerate(fractions) if f > 0]
    if total >= len(wanted):
        for i in wanted:
            if counts[i] == 0:
                donor = max(range(len(counts)), key=lambda j: counts[j])
                counts[donor] -= 1
                counts[i] += 1
    return counts
