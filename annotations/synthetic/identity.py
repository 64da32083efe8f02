"""Made-up patient and study identifiers, seeded, and distinctive enough to grep for.

Every value is invented from syllables that do not form common words, so a
de-identification test can search exported files for them without false hits.
"""

from __future__ import annotations

import numpy as np

_SYLLABLES = ["zor", "vak", "quel", "mir", "thu", "dax", "nyr", "plo", "sev", "kra", "wib", "yst",
              "fen", "gol", "hux", "jor", "lym", "oct", "rav", "ubr"]
_STREET = ["Qoravelle", "Zintharo", "Vexmund", "Plovenkar", "Thuraxis"]


def _word(rng: np.random.Generator, syllables: int) -> str:
    return "".join(rng.choice(_SYLLABLES, size=syllables)).capitalize()


def _digits(rng: np.random.Generator, count: int) -> str:
    return "".join(str(d) for d in rng.integers(0, 10, size=count))


def made_up_patient(rng: np.random.Generator) -> dict[str, str]:
    year = int(rng.integers(1935, 1990))
    birth = f"{year:04d}{int(rng.integers(1, 13)):02d}{int(rng.integers(1, 29)):02d}"
    study_year = int(rng.integers(2015, 2026))
    return {
        "PatientName": f"{_word(rng, 3)}^{_word(rng, 2)}",
        "PatientID": f"SYN{_digits(rng, 7)}",
        "PatientBirthDate": birth,
        "PatientSex": str(rng.choice(["M", "F"])),
        "InstitutionName": f"{_word(rng, 2)} {rng.choice(_STREET)} Heart Centre",
        "InstitutionAddress": f"{int(rng.integers(1, 300))} {_word(rng, 2)} Street, {_word(rng, 2)}",
        "ReferringPhysicianName": f"{_word(rng, 3)}^{_word(rng, 2)}^^Dr",
        "PerformingPhysicianName": f"{_word(rng, 3)}^{_word(rng, 2)}^^Dr",
        "OperatorsName": f"{_word(rng, 3)}^{_word(rng, 2)}",
        "AccessionNumber": f"ACC{_digits(rng, 8)}",
        "StudyID": f"ST{_digits(rng, 5)}",
        "StudyDate": f"{study_year:04d}{int(rng.integers(1, 13)):02d}{int(rng.integers(1, 29)):02d}",
        "StudyTime": f"{int(rng.integers(7, 19)):02d}{int(rng.integers(0, 60)):02d}{int(rng.integers(0, 60)):02d}",
        "StationName": f"CATHLAB-{_word(rng, 2).upper()}",
        "DeviceSerialNumber": f"SN{_digits(rng, 6)}",
    }
