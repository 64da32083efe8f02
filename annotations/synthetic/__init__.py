"""Synthetic coronary X-ray runs with ground-truth guidewire-tip boxes and two simulated
annotators, written as a real XA DICOM, PNG frames and LabelMe files.

``generate_case`` is pure numpy/OpenCV (the tracker's trainer calls it on the fly);
``write_case`` and ``generate_dataset`` put cases on disk.
"""

from annotations.synthetic.annotators import AnnotatorEvent, AnnotatorReadings, simulate_annotators
from annotations.synthetic.generator import LOOKS, SyntheticCase, generate_case
from annotations.synthetic.writer import generate_dataset, write_case

__all__ = ["LOOKS", "AnnotatorEvent", "AnnotatorReadings", "SyntheticCase", "generate_case",
           "generate_dataset", "simulate_annotators", "write_case"]
