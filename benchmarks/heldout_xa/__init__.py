"""A second, independent generator of synthetic X-ray angiography runs, for evaluation only.

It shares no code with ``annotations.synthetic`` (the generator the tracker trains on): the
anatomy is a moving 3-D heart projected by a C-arm, devices are tubes whose line integrals of
attenuation are exact chords, the contrast is transported along the vessels, and a detector
model (Poisson quanta, scintillator blur, glare, electronic noise, lag, log or linear transfer,
DSA, windowing, 8-16 bit storage) turns it into DICOM. Every axis of variation is a named
family recorded in the ground truth so that results can be split by it. See
docs/heldout-generator.md.

    python -m benchmarks.heldout_xa OUT --runs 24 --seed 1
    python -m benchmarks.heldout_xa.summary OUT
"""

from benchmarks.heldout_xa.dataset import generate_run, generate_set
from benchmarks.heldout_xa.families import FAMILIES, Pins

__all__ = ["FAMILIES", "Pins", "generate_run", "generate_set"]
