"""A synthetic case from the generator (real XA DICOM with made-up identifiers, two
simulated annotators) imported into a workspace and exported de-identified in every
format: none of its identifiers in any byte or file name."""

from __future__ import annotations

import pytest

from annotations.store import Workspace
from annotations.synthetic import generate_case, write_case
from exporters import FORMATS, ExportOptions, export


@pytest.fixture(scope="module")
def synthetic_workspace(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    case = generate_case(5, frames=8, size=256)
    folder = write_case(case, root / f"{case.patient['PatientID']}_{case.patient['PatientName'].split('^')[0]}")
    workspace = root / "workspace"
    with Workspace.open(workspace, create=True) as opened:
        name = case.patient["PatientID"]
        opened.import_case(name, folder / "run.dcm", folder / "annotator_a", folder / "annotator_b")
        # A reviewer who is also the performing physician, with a reason that names the patient.
        family_name = case.patient["PatientName"].split("^")[0]
        reviewer = case.patient["PerformingPhysicianName"].split("^")[0]
        for state in opened.frame_states(name)[:3]:
            if state.status == "disagreement":
                opened.decide(name, state.frame, reviewer, "accept_a", reason=f"A is right, {family_name} breathed")
        cases = opened.reconciled_cases()
    values = set()
    for key, value in case.patient.items():
        if key == "PatientSex":
            continue
        values.add(value)
        values.update(part for part in value.split("^") if len(part) >= 4)
    return cases, sorted(values), root


def found(folder, values) -> set[str]:
    hits = set()
    for path in folder.rglob("*"):
        name = path.relative_to(folder).as_posix().lower()
        data = path.read_bytes().lower() if path.is_file() else b""
        hits.update(v for v in values if v.lower() in name or v.lower().encode() in data)
    return hits


@pytest.mark.parametrize("format_name", sorted(FORMATS))
def test_synthetic_case_exports_without_its_identifiers(synthetic_workspace, tmp_path, format_name):
    cases, values, _ = synthetic_workspace
    assert sum(label.trusted for label in cases[0].labels) > 0  # the simulated readers agree on some frames
    plain = export(cases, tmp_path / "plain", format_name, ExportOptions(include_unconfirmed=True))
    assert found(plain.path, values)  # the case is named by its patient ID: the check can fail
    clean = export(cases, tmp_path / "clean", format_name, ExportOptions(deidentify=True, include_unconfirmed=True))
    assert found(clean.path, values) == set()
    assert clean.manifest["exported"]["box"] > 0
    assert "breathed" not in (clean.path / "decisions.csv").read_text()  # free text is dropped
    kept = export(cases, tmp_path / "kept", format_name,
                  ExportOptions(deidentify=True, include_unconfirmed=True, keep_free_text=True))
    assert found(kept.path, values) == set()
    assert "[removed] breathed" in (kept.path / "decisions.csv").read_text()
