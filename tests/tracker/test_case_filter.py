"""The case filter: fitted on views of a target beside a look-alike, it answers to the target only,
and the mirrored network hands it the crop's own features."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tracker.case_filter import CaseFilter

STRIDE, CELLS, CHANNELS = 4, 24, 8


def _crop(rng, target_cell, lookalike_cell, target_look, lookalike_look, noise=0.1):
    """Features of a crop: noise, the target's pattern at its cell and the look-alike's at its own;
    they share part of their pattern, as two device ends do for the network."""
    features = rng.normal(scale=noise, size=(1, CHANNELS, CELLS, CELLS)).astype(np.float32)
    for (row, col), look in ((target_cell, target_look), (lookalike_cell, lookalike_look)):
        features[0, :, row, col] += look
    return torch.from_numpy(features)


def test_the_filter_tells_the_target_from_a_lookalike_it_saw_beside_it():
    """The look-alike shares the target's pattern and more of it: matching the target's own pattern
    (what a template does) scores it higher in most draws. Fitted on four views with the look-alike
    beside the target, the filter answers to the target in a new crop, in every draw."""
    target_answers, lookalike_answers, template_prefers_lookalike = [], [], 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        shared = rng.normal(size=CHANNELS).astype(np.float32)
        target_look = shared + 0.6 * rng.normal(size=CHANNELS).astype(np.float32)
        lookalike_look = 1.5 * shared + 0.6 * rng.normal(size=CHANNELS).astype(np.float32)
        fitted = CaseFilter(STRIDE)
        for target, lookalike in (((12, 12), (12, 18)), ((6, 6), (6, 12)), ((18, 6), (10, 6)), ((6, 18), (14, 18))):
            fitted.add(_crop(rng, target, lookalike, target_look, lookalike_look), (target[1] * STRIDE, target[0] * STRIDE))
        fitted.fit()
        crop = _crop(rng, (10, 14), (10, 8), target_look, lookalike_look)  # both elsewhere, sides swapped
        answer = fitted.response(crop)
        assert answer.min() >= 0.0 and answer.max() <= 1.0
        target_answers.append(answer[9:12, 13:16].max())  # the label is a Gaussian over cells
        lookalike_answers.append(answer[9:12, 7:10].max())
        matched = np.einsum("c,chw->hw", target_look, crop[0].numpy())
        template_prefers_lookalike += matched[10, 8] > matched[10, 14]
    assert template_prefers_lookalike >= 3
    assert all(t > 0.7 and t > look for t, look in zip(target_answers, lookalike_answers))
    assert np.mean(lookalike_answers) < 0.4 * np.mean(target_answers)


def test_a_filter_with_no_views_refuses_to_fit():
    with pytest.raises(ValueError, match="no view"):
        CaseFilter(STRIDE).fit()
