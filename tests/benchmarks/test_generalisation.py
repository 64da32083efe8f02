"""The generalisation benchmark on short runs of the training generator, and its paired comparison:
a difference that every run shows is beyond noise, one that a single run carries is not."""

from __future__ import annotations

import pytest

from benchmarks.generalisation import CONFIDENT, FAILURE_PX, benchmark, print_report
from benchmarks.paired import paired_difference, rate_metrics
from benchmarks.sets import training_runs

OVER_5PX = rate_metrics(FAILURE_PX, CONFIDENT)["track"]["over_5px"]


def _record(errors: list[float]) -> dict:
    return {"error": errors, "confidence": [0.9] * len(errors)}


def test_a_difference_every_run_shows_is_beyond_noise_and_one_run_is_not():
    first = {f"run_{k}": _record([1.0] * 10) for k in range(8)}
    same = paired_difference(first, dict(first), OVER_5PX)
    assert same["difference"] == 0.0 and same["ci95"] == [0.0, 0.0] and not same["beyond_noise"]

    worse_everywhere = {name: _record([1.0] * 8 + [9.0] * 2) for name in first}
    figure = paired_difference(first, worse_everywhere, OVER_5PX)
    assert figure["difference"] == pytest.approx(0.2) and figure["runs"] == 8
    assert figure["ci95"][0] > 0 and figure["beyond_noise"]

    one_run_lost = dict(first, run_0=_record([9.0] * 10))
    figure = paired_difference(first, one_run_lost, OVER_5PX)
    assert figure["difference"] == pytest.approx(10 / 80)
    assert figure["ci95"][0] <= 0.0 < figure["ci95"][1] and not figure["beyond_noise"]


def test_runs_only_one_tracker_was_scored_on_are_left_out():
    first = {"a": _record([1.0, 9.0]), "b": _record([])}
    other = {"a": _record([9.0, 9.0]), "c": _record([9.0])}
    figure = paired_difference(first, other, OVER_5PX)
    assert figure["runs"] == 1 and figure["difference"] == pytest.approx(0.5)
    assert paired_difference({"b": _record([])}, other, OVER_5PX) is None


def test_the_benchmark_sets_each_tracker_against_the_first_on_the_same_runs(capsys):
    runs = training_runs([990000, 990001], frames=24)
    report = benchmark(runs, ["ncc", "ncc+kalman"], every=8, workers=1)
    row = report["paired"][("training", "ncc+kalman")]
    assert set(row) == {"track_over_5px", "track_confident_wrong", "propose_bad", "propose_flagged",
                        "propose_bad_unflagged"}
    first, other = report["track"][("training", "ncc")], report["track"][("training", "ncc+kalman")]
    assert row["track_over_5px"]["difference"] == pytest.approx(other["over_5px"] - first["over_5px"])
    print_report(report, every=8)
    out = capsys.readouterr().out
    assert "## Against ncc, paired over runs" in out and "| training | ncc+kalman | 2 |" in out
