"""The held-out figures' intervals: a bootstrap over whole runs."""

import numpy as np
import pytest

from tracker.evaluate import run_bootstrap


def test_identical_runs_give_an_interval_of_one_point():
    runs = [np.array([0.5, 1.0, 6.0, 0.5])] * 10
    figures = run_bootstrap(runs)
    assert figures["mean_center_error_px_ci95"] == pytest.approx([2.0, 2.0])
    assert figures["failure_rate_ci95"] == pytest.approx([0.25, 0.25])


def test_one_lost_run_among_many_makes_the_interval_wide_and_it_holds_the_estimate():
    rng = np.random.default_rng(1)
    runs = [rng.uniform(0.2, 1.0, 80) for _ in range(47)] + [np.full(80, 40.0)]
    pooled = np.concatenate(runs)
    figures = run_bootstrap(runs)
    low, high = figures["mean_center_error_px_ci95"]
    assert low < pooled.mean() < high
    assert low < 0.7 and high > 2.0  # one run of 48 moves the mean by about 0.8 px either way
    low, high = figures["failure_rate_ci95"]
    assert low == 0.0 and 0.02 < high < 0.07
    assert run_bootstrap(runs) == figures  # a fixed seed: the same runs, the same interval


def test_runs_of_different_lengths_weigh_by_their_frames():
    runs = [np.zeros(90), np.full(10, 10.0)]
    low, high = run_bootstrap(runs, resamples=4000)["mean_center_error_px_ci95"]
    assert low == 0.0 and high == 10.0  # all-short and all-long resamples both occur
    assert run_bootstrap([]) == {"mean_center_error_px_ci95": None, "failure_rate_ci95": None}
