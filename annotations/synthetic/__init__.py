"""Synthetic coronary X-ray runs with ground-truth boxes on a device end (a guidewire's coil tip,
a guiding catheter's end, a balloon or stent marker, a microcatheter's tip) and two simulated
annotators, written as a real XA DICOM, PNG frames and LabelMe files.

``generate_case`` is pure numpy/OpenCV (the tracker's trainer calls it on the fly); each run
draws one value per family (families.py), which ``families=`` pins, restricts or excludes.
``write_case`` and ``generate_dataset`` put cases on disk.
"""

from annotations.synthetic.annotators import AnnotatorEvent, AnnotatorReadings, simulate_annotators
from annotations.synthetic.families import FAMILIES, excluding
from annotations.synthetic.generator import LOOKS, SyntheticCase, generate_case
from annotations.synthetic.writer import generate_dataset, write_case

__all__ = ["FAMILIES", "LOOKS", "AnnotatorEvent", "AnnotatorReadings", "SyntheticCase", "excluding", "generate_case",
           "generate_dataset", "simulate_annotators", "write_case"]
