"""Fixtures for the exporter tests (the case builders live in exporter_cases.py)."""

from __future__ import annotations

import pytest

from annotations.reconciled import ReconciledCase
from tests.exporters.exporter_cases import PATIENT, make_case, other_patient


@pytest.fixture
def identified_case(tmp_path) -> ReconciledCase:
    """A case named after its patient, from a file named after the patient ID."""
    return make_case(tmp_path / "sources" / "Zyxwvut_Quentinius", f"Zyxwvut_{PATIENT['PatientID']}", PATIENT)


@pytest.fixture
def many_cases(tmp_path) -> list[ReconciledCase]:
    """Ten cases of eight patients (patients 0 and 1 have two runs each)."""
    cases = []
    for number in range(10):
        patient = other_patient(min(number, 7) if number < 8 else number - 8)
        cases.append(make_case(tmp_path / "sources" / f"run{number}", f"case_{number:02d}", patient, seed=number))
    return cases
