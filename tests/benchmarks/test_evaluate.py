"""The held-out figures' intervals: a bootstrap over whole runs."""

import numpy as np
import pytest

from tracker.bench import run_bootstrap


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


def test_paired_difference_resolves_a_gain_that_the_spread_of_runs_hides():
    from benchmarks.evaluate import paired_difference

    rng = np.random.default_rng(2)
    hardness = rng.uniform(0.5, 20.0, 48)  # runs differ far more than the two trackers do
    before = [{"seed": s, "mean_center_error_px": h, "failure_rate": h / 100} for s, h in enumerate(hardness)]
    after = [{"seed": s, "mean_center_error_px": h - 0.3 + rng.normal(0, 0.1), "failure_rate": h / 100 - 0.01}
             for s, h in enumerate(hardness)]
    figures = paired_difference(before, after)
    assert figures["runs"] == 48
    low, high = figures["mean_center_error_px"]["ci95"]
    assert low < -0.3 < high and high < 0  # the gain is resolved
    assert figures["mean_center_error_px"]["runs_better"] >= 46
    assert figures["failure_rate"]["change"] == pytest.approx(-0.01)
    separate = run_bootstrap([np.full(10, h) for h in hardness])["mean_center_error_px_ci95"]
    assert separate[1] - separate[0] > 10 * (high - low)


def test_paired_difference_uses_only_shared_runs_and_refuses_none():
    from benchmarks.evaluate import paired_difference

    one = [{"seed": 1, "mean_center_error_px": 1.0, "failure_rate": 0.0},
           {"seed": 2, "mean_center_error_px": 9.0, "failure_rate": 0.5}]
    other = [{"seed": 2, "mean_center_error_px": 3.0, "failure_rate": 0.1}]
    figures = paired_difference(one, other)
    assert figures["runs"] == 1 and figures["mean_center_error_px"]["change"] == pytest.approx(-6.0)
    with pytest.raises(ValueError, match="share no run"):
        paired_difference(one, [{"seed": 7, "mean_center_error_px": 1.0, "failure_rate": 0.0}])


# The network alone, without its mirror image, for the runs chosen before the mirror average was on (as in
# test_runtime.py's ALONE)
ALONE = ("--policy", "mirror_average=false")


def _run(tmp_path, *args: str) -> dict:
    """``python -m benchmarks.evaluate ARGS --json OUT``: exit 0, and the figures it wrote."""
    import json

    from benchmarks.evaluate import main

    out = tmp_path / "figures.json"
    assert main([*args, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def test_the_command_compares_with_a_baseline_on_the_same_runs(tmp_path):
    figures = _run(tmp_path, "--seeds", "9000,9001", "--frames", "12", "--baseline", "shipped")
    assert figures["seeds"] == [9000, 9001] and len(figures["per_case"]) == 2
    low, high = figures["mean_center_error_px_ci95"]
    assert low <= figures["mean_center_error_px"] <= high
    against = figures["against_baseline"]  # the shipped weights against themselves: no change
    assert against["baseline"].startswith("siamese-light-") and against["runs"] == 2
    assert against["mean_center_error_px"] == {"change": 0.0, "ci95": [0.0, 0.0], "runs_better": 0, "runs_worse": 0}


def test_the_command_measures_the_coil_walk_against_the_same_weights_without_it(tmp_path, previous_network):
    # 9715: a run that the network shipped before the average (conftest) loses without the walk
    # to the coil's other end for most of its frames (93 % failed, 52 frames there, against none
    # with it)
    against = _run(tmp_path, "--weights", previous_network, "--seeds", "9715",
                   "--baseline-without-coil-walk")["against_baseline"]
    assert against["baseline"].endswith(" without the coil walk") and against["runs"] == 1
    assert against["failure_rate"]["change"] < -0.3 and against["failure_rate"]["runs_better"] == 1


def test_the_command_measures_the_distractors_against_the_same_weights_without_them(tmp_path, averaged_network):
    # 30082, the network shipped at stops 26-37 (conftest): without the distractors the lost tip is
    # found again on the catheter's tip, 100 px away, for the rest of the run (test_distractors.py); on
    # most runs they change nothing
    against = _run(tmp_path, "--weights", averaged_network, "--seeds", "30082",
                   "--baseline-without-distractors")["against_baseline"]
    assert against["baseline"].endswith(" without the distractors") and against["runs"] == 1
    change = against["mean_center_error_px"]
    assert change["change"] < -10.0 and change["runs_better"] == 1


def test_the_command_measures_the_working_scale_on_1024_px_runs(tmp_path):
    # 9700 at 1024 px: lost at native resolution by the old search policy, kept at 512
    # (test_runtime.py); with the default policy native resolution keeps it too, less precisely
    figures = _run(tmp_path, "--seeds", "9700", "--size", "1024", "--baseline-without-working-scale")
    assert figures["frame_size_px"] == 1024 and figures["per_case"][0]["failure_rate"] < 0.05
    against = figures["against_baseline"]
    assert against["baseline"].endswith(" without the working scale") and against["runs"] == 1
    change = against["mean_center_error_px"]
    assert change["change"] != 0.0 and change["runs_better"] + change["runs_worse"] == 1  # another tracker ran


def test_the_command_measures_the_motion_context_against_the_velocity_prediction_alone(tmp_path, one_network):
    # 9731: a tip that moves 12, 21 and 19 px in three frames, lost behind the velocity prediction
    # by one network (test_runtime.py; 47 % of the frames fail without the motion context, 6 % with it)
    against = _run(tmp_path, "--weights", one_network, "--seeds", "9731",
                   "--baseline-without-motion-context")["against_baseline"]
    assert against["baseline"].endswith(" without the motion context") and against["runs"] == 1
    assert against["failure_rate"]["change"] < -0.3 and against["failure_rate"]["runs_better"] == 1


def test_the_command_measures_the_carried_position_against_a_position_held_still(tmp_path, one_network):
    # 11002: held still, with a reach grown by 15 px a lost frame, one network's track fails 40 % of
    # the frames; carried, with a reach growing by 5 px, 1.5 %. (11003, chosen before, shows it no
    # more since the distractors keep their patches of init: one network fails 51 % of it either way)
    against = _run(tmp_path, "--weights", one_network, "--seeds", "11002", *ALONE,
                   "--baseline-without-carried-position")["against_baseline"]
    assert against["baseline"].endswith(" without the carried position") and against["runs"] == 1
    assert against["failure_rate"]["change"] < -0.3 and against["failure_rate"]["runs_better"] == 1


def test_the_command_measures_the_weak_peak_check_against_taking_every_peak_within_reach(tmp_path, one_network):
    # 11046: a weak peak 12 px beside the hidden tip, taken, leads one network's track off it
    # (16 % failed frames; 49 % while the distractors took their patches again); not taken, 4 %
    # (test_runtime.py)
    against = _run(tmp_path, "--weights", one_network, "--seeds", "11046", *ALONE,
                   "--baseline-without-weak-peak-check")["against_baseline"]
    assert against["baseline"].endswith(" without the weak peak check") and against["runs"] == 1
    assert against["failure_rate"]["change"] < -0.1 and against["failure_rate"]["runs_better"] == 1
    assert against["mean_center_error_px"]["change"] < 0


def test_the_command_measures_the_mirror_average_against_the_network_alone(tmp_path, averaged_network):
    # 166239 (test_runtime.py), the network shipped at stops 26-37 (conftest): the network alone loses
    # the tip at frame 9 to a look-alike 63 px away and stays there for 28 frames; averaged with its
    # mirror image it fails no frame of the run
    against = _run(tmp_path, "--weights", averaged_network, "--seeds", "166239",
                   "--baseline-without-mirror-average")["against_baseline"]
    assert against["baseline"].endswith(" without the mirror average") and against["runs"] == 1
    assert against["failure_rate"]["change"] < -0.2 and against["failure_rate"]["runs_better"] == 1


def test_a_policy_field_is_set_for_every_tracker_and_a_wrong_one_is_refused(capsys):
    from benchmarks.evaluate import main, search_policy

    policy = search_policy(["mirror_average=false", "weak_score=none", "max_jump_px=35", "rival_score=0.9"])
    assert (policy.mirror_average, policy.weak_score, policy.max_jump_px, policy.rival_score) == (False, None, 35.0, 0.9)
    for wrong, said in [("no_such_field=1", "has no field 'no_such_field'"),
                        ("coil_walk=1", "not a number or a flag"), ("mirror_average=maybe", "expects bool"),
                        ("max_jump_px=none", "expects float"),
                        ("mirror_average", "expected KEY=VALUE")]:
        with pytest.raises(SystemExit) as exit_info:
            main(["--seeds", "9600", "--policy", wrong])
        assert exit_info.value.code == 2 and said in capsys.readouterr().err


def test_runs_shared_among_processes_give_the_same_tracks_as_one_process():
    """The release tracks its 400 calibration runs in two processes, and ``--workers`` the large
    checks: the scores and errors must be those of one process, run for run, in the seeds' order,
    for each tracker named."""
    from benchmarks.evaluate import evaluate_in_processes, search_policy
    from tracker.models.weights import DEFAULT_WEIGHTS

    seeds = [9600, 9601, 9602]
    named = [(DEFAULT_WEIGHTS, None), (DEFAULT_WEIGHTS, search_policy(["mirror_average=false"]))]
    one = evaluate_in_processes(named, seeds, 20, workers=1)
    two = evaluate_in_processes(named, seeds, 20, workers=2)
    for alone, shared in zip(one, two, strict=True):
        assert alone["frames_scored"] > 40 and shared["seeds"] == seeds
        assert shared["_scores"] == alone["_scores"] and shared["_errors"] == alone["_errors"]
        assert shared["per_case"] == alone["per_case"]
    assert one[0]["_scores"] != one[1]["_scores"]  # two trackers, each with its own policy


def test_the_command_takes_seed_spans_and_lists_together_and_shares_them_among_processes(tmp_path):
    figures = _run(tmp_path, "--seeds", "9000,9002:9004", "--frames", "12", "--workers", "2",
                   "--baseline", "shipped")
    assert figures["seeds"] == [9000, 9002, 9003] and len(figures["per_case"]) == 3
    assert figures["against_baseline"]["runs"] == 3
    assert figures["against_baseline"]["failure_rate"]["change"] == 0.0  # the shipped weights against themselves


def test_a_refit_of_the_confidence_keeps_the_mirror_offset_the_release_fitted(tmp_path):
    """``--fit-calibration`` replaces the Platt fit in the weights file, not the mirror average's
    offset beside it: without the offset the refitted scores would belong to another tracker."""
    from benchmarks.evaluate import store_calibration
    from tracker.models.weights import DEFAULT_WEIGHTS
    from tracker.runtime import SiameseTracker

    weights = tmp_path / "offset.pt"
    weights.write_bytes(DEFAULT_WEIGHTS.read_bytes())
    mirror = {"offset_px": 0.25, "standard_error_px": 0.01, "crops": 9, "seeds": "1,2"}
    store_calibration(weights, {"a": 1.0, "b": 0.0, "mirror_offset_px": 0.25, "mirror_offset": mirror})
    figures = _run(tmp_path, "--weights", str(weights), "--seeds", "9600", "--frames", "12", "--fit-calibration")
    refitted = SiameseTracker(str(weights), num_threads=1).calibration
    assert refitted["seeds"] == "9600" and refitted["a"] != 1.0 and figures["calibration"] == refitted
    assert refitted["mirror_offset_px"] == 0.25 and refitted["mirror_offset"] == mirror
