"""--deidentify: no made-up identifier of the source DICOM (names, ID, birth date,
institution, physicians, and the file name that carries the ID) in any byte or any file
name of an export, in every format; the same export without it does carry some."""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile

import pydicom
import pytest

from annotations.errors import TiptrackError
from exporters import FORMATS, ExportOptions, export
from exporters.archive import zip_folder
from exporters.deidentify import Deidentifier, identifying_values
from tests.exporters.exporter_cases import IDENTIFYING_STRINGS, PATIENT


def found_identifiers(folder) -> set[str]:
    found = set()
    for path in folder.rglob("*"):
        relative = path.relative_to(folder).as_posix().lower()
        data = path.read_bytes().lower() if path.is_file() else b""
        for value in IDENTIFYING_STRINGS:
            if value.lower() in relative or value.lower().encode() in data:
                found.add(value)
    return found


@pytest.mark.parametrize("format_name", sorted(FORMATS))
@pytest.mark.parametrize("include_unconfirmed", [False, True])
def test_deidentified_export_holds_no_identifier_anywhere(identified_case, tmp_path, format_name, include_unconfirmed):
    source_header = pydicom.dcmread(identified_case.sequence_path)
    assert str(source_header.PatientName) == PATIENT["PatientName"]  # the source really carries them
    assert PATIENT["PatientID"] in identified_case.sequence_path and PATIENT["PatientID"] in identified_case.name

    plain = export([identified_case], tmp_path / "plain", format_name, ExportOptions(include_unconfirmed=include_unconfirmed))
    assert found_identifiers(plain.path), "the check must be able to fail: a plain export names the patient"

    options = ExportOptions(deidentify=True, include_unconfirmed=include_unconfirmed)
    clean = export([identified_case], tmp_path / "clean", format_name, options)
    assert found_identifiers(clean.path) == set()
    archive = zip_folder(clean.path)
    assert not any(v.lower().encode() in archive.lower() for v in IDENTIFYING_STRINGS)
    with zipfile.ZipFile(io.BytesIO(archive)) as opened:
        assert len(opened.namelist()) == len(plain.manifest["files"]) + 1
    manifest = json.loads((clean.path / "manifest.json").read_text())
    assert all("source" not in case for case in manifest["cases"])
    assert manifest["options"]["deidentify"] is True


def test_scrubbed_reason_keeps_the_rest_of_the_text(identified_case, tmp_path):
    options = ExportOptions(deidentify=True, keep_free_text=True)
    result = export([identified_case], tmp_path / "out", "coco", options)
    text = (result.path / "decisions.csv").read_text()
    assert "B is right; [removed] moved" in text
    assert result.manifest["options"]["free_text"] == "scrubbed"


def test_identifying_values_come_from_the_basic_profile(identified_case):
    values = identifying_values(pydicom.dcmread(identified_case.sequence_path, stop_before_pixels=True))
    for value in ("Zyxwvut^Quentinius", "Zyxwvut", "Quentinius", "PID7734XQ", "19431207",
                  "Saint Ophelia Marbleworth Hospital", "Pemberwick", "Grumbleton", "Quillfeather"):
        assert value in values
    assert "XA" not in values and "ImagerPixelSpacing" not in values
    assert identifying_values(None) == frozenset()


def test_pseudonyms_are_stable_under_a_key_and_unlinkable_without_one(identified_case, tmp_path):
    def names(out, key):
        result = export([identified_case], tmp_path / out, "got10k", ExportOptions(deidentify=True, pseudonym_key=key))
        return json.loads((result.path / "splits.json").read_text())["train"]

    assert names("a", "secret") == names("b", "secret")
    assert names("c", None) != names("d", None)
    assert Deidentifier(True, "k").case_name("x") != Deidentifier(True, "other").case_name("x")


def test_an_identifier_that_would_leak_stops_the_export(identified_case, tmp_path):
    # Thresholds are copied into the manifest as they are; one carrying a name must not ship.
    leaky = dataclasses.replace(identified_case, thresholds={"note": "Quentinius"})
    with pytest.raises(TiptrackError, match="de-identification check failed"):
        export([leaky], tmp_path / "out", "yolo", ExportOptions(deidentify=True))
    assert not (tmp_path / "out").exists()
