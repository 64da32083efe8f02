"""Synthetic coronary X-ray runs with ground-truth guidewire-tip boxes and two simulated
annotators, written as a real XA DICOM, PNG frames and LabelMe files."""

from annotations.synthetic.generator import LOOKS, SyntheticCase, generate_case

__all__ = ["LOOKS", "SyntheticCase", "generate_case"]
