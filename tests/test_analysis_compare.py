"""CoT against a reference from two results files: same command, same measured speed, both tracking."""

from __future__ import annotations

import math

import pytest

from aerloco.analysis.compare import POOLS, compare_cot, counted, misses, pooled_reference, spread
from aerloco.analysis.gait import GaitStats
from aerloco.analysis.report import SpeedResult, save_results
from aerloco.cli import main
from conftest import cli_option

TROT = GaitStats("trot", (0.6,) * 4, 0.6, 2.0, (0.0, 0.5, 0.5, 0.0), (1.0,) * 4, (2.0,) * 4, 10, 0.1)


def speed(command: float, measured: float, cot: float, survival: float = 1.0) -> SpeedResult:
    error = abs(measured - command)
    return SpeedResult(command, measured, error, survival, 0.0, cot, TROT)


# The reference tracks exactly: its CoT curve over measured speed is (0.5, 0.30), (1.0, 0.32), (1.5, 0.36).
REFERENCE = [speed(0.5, 0.5, 0.30), speed(1.0, 1.0, 0.32), speed(1.5, 1.5, 0.36)]
POLICY = [
    speed(0.5, 0.45, 0.27),  # slower than the reference's slowest measured speed: no reading there
    speed(1.0, 0.9, 0.33),
    speed(1.5, 1.5, 0.30, survival=0.5),  # a fall: the speed does not count
]


# A second seed that tracks everywhere: changes -0.2, -0.1 and +0.05 at 0.5, 1.0 and 1.5 m/s.
SECOND = [speed(0.5, 0.5, 0.24), speed(1.0, 1.0, 0.288), speed(1.5, 1.5, 0.378)]


def test_same_command_and_same_measured_speed_readings():
    slow, mid, fell = compare_cot(POLICY, REFERENCE)
    assert mid.change == pytest.approx(0.33 / 0.32 - 1)  # +3.125 %
    # The reference at 0.9 m/s: 0.30 + (0.32 - 0.30) * (0.9 - 0.5) / (1.0 - 0.5) = 0.316.
    assert mid.reference_cot_at_measured == pytest.approx(0.316)
    assert mid.change_at_measured == pytest.approx(0.33 / 0.316 - 1)
    assert slow.change == pytest.approx(0.27 / 0.30 - 1)
    assert math.isnan(slow.reference_cot_at_measured)
    assert slow.both_track and mid.both_track and not fell.both_track


def test_only_speeds_where_both_track_inside_the_range_are_judged():
    comparisons = compare_cot(POLICY, REFERENCE)
    kept = counted(comparisons, 0.5, 1.5)
    assert [c.command_vx for c in kept] == [0.5, 1.0]
    assert [c.command_vx for c in misses(kept)] == [1.0]
    assert [c.command_vx for c in misses(kept, at_measured=True)] == [1.0]  # no reading at 0.5: no miss
    assert [c.command_vx for c in counted(comparisons, 0.75, 1.5)] == [1.0]


def test_a_tracking_bound_tighter_than_the_error_drops_the_speed():
    # The policy's error at 1.0 m/s is 0.1 m/s; the reference's is 0.
    assert not compare_cot(POLICY, REFERENCE, max_error_mps=0.05)[1].both_track
    assert compare_cot(POLICY, REFERENCE, max_error_mps=0.15)[1].both_track


def test_spread_sums_up_each_speed_over_the_policies_that_track_there():
    at_05, at_10, at_15 = spread([compare_cot(POLICY, REFERENCE), compare_cot(SECOND, REFERENCE)], 0.5, 1.5)
    assert at_05.changes == pytest.approx((0.27 / 0.30 - 1, -0.2))  # (-0.1, -0.2)
    assert at_05.mean == pytest.approx(-0.15) and at_05.cheaper == 2
    assert at_10.changes == pytest.approx((0.03125, -0.1))
    assert (at_10.lowest, at_10.highest, at_10.cheaper) == (pytest.approx(-0.1), pytest.approx(0.03125), 1)
    # POLICY falls at 1.5 m/s, so only SECOND counts there.
    assert at_15.changes == pytest.approx((0.05,)) and at_15.policies == 2 and at_15.cheaper == 0
    assert at_15.reference_cot == 0.36
    assert [s.command_vx for s in spread([compare_cot(SECOND, REFERENCE)], 0.75, 1.5)] == [1.0, 1.5]


def test_spread_of_a_speed_no_policy_tracks_is_empty_not_an_error():
    (fell,) = spread([compare_cot(POLICY, REFERENCE)], 1.5, 1.5)
    assert fell.changes == () and math.isnan(fell.mean) and math.isnan(fell.lowest) and fell.cheaper == 0


@pytest.fixture
def files(tmp_path):
    policy = save_results(tmp_path / "policy" / "results.json", "aer", POLICY)
    reference = save_results(tmp_path / "baseline.json", "velocity", REFERENCE)
    return policy.parent, reference


def test_compare_command_prints_the_misses_and_checks(files, capsys):
    policy, reference = files
    assert main(["compare", str(policy), str(reference), "--range", "0.5:1.5"]) == 0
    out = capsys.readouterr().out
    assert (
        "not below the reference at every speed from 0.5 to 1.5 m/s where both track: above at 1 (+3.1 %)"
        in out
    )
    assert "at the same measured speed above at 1 (+4.4 %)" in out  # 0.33 / 0.316 - 1 = +4.43 %
    assert main(["compare", str(policy), str(reference), "--range", "0.5:1.5", "--check"]) == 1
    assert main(["compare", str(policy), str(reference), "--range", "0.5:0.5", "--check"]) == 0
    assert (
        "below the reference at every speed from 0.5 to 0.5 m/s where both track (1)"
        in capsys.readouterr().out
    )


def test_compare_refuses_a_file_that_is_not_results_in_one_line(files, tmp_path, capsys):
    policy, _ = files
    bad = tmp_path / "notes.json"
    bad.write_text("speeds: none")
    assert main(["compare", str(policy), str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"aerloco: error: {bad}: not a results file, not JSON") and "\n" not in err


def test_compare_several_policies_prints_each_verdict_the_spread_and_the_count(files, tmp_path, capsys):
    policy, reference = files
    second = save_results(tmp_path / "second" / "results.json", "aer-s1", SECOND).parent
    argv = ["compare", str(policy), str(second), str(reference)]
    assert main([*argv, "--range", "0.5:1.5"]) == 0
    out = capsys.readouterr().out
    verdict = (
        "not below the reference at every speed from 0.5 to 1.5 m/s where both track: above at 1.5 (+5.0 %)"
    )
    assert f"{second}: {verdict}" in out
    assert "0 of 2 below the reference at every speed from 0.5 to 1.5 m/s where both track" in out
    assert "-15.0 %" in out and "1 of 2" in out  # the mean at 0.5 m/s; counted at 1.5 m/s
    assert main([*argv, "--range", "0.5:1.5", "--check"]) == 1
    assert main([*argv, "--range", "0.5:0.5", "--check"]) == 0
    assert "2 of 2 below the reference at every speed from 0.5 to 0.5 m/s" in capsys.readouterr().out
    assert main(argv) == 0  # no --range: every speed of the sweep is judged
    assert (
        "0 of 2 below the reference at every speed of the sweep where both track" in capsys.readouterr().out
    )


# A cheaper second seed of the reference, which falls at 1.5 m/s: CoT 0.26 and 0.30 at 0.5 and 1.0 m/s.
REFERENCE_S1 = [speed(0.5, 0.5, 0.26), speed(1.0, 0.96, 0.30), speed(1.5, 1.5, 0.30, survival=0.75)]


def test_pooled_reference_takes_the_mean_or_the_cheapest_seed_and_tracks_only_where_all_do():
    mean = pooled_reference([REFERENCE, REFERENCE_S1], "mean")
    assert [r.cot for r in mean] == pytest.approx([0.28, 0.31, 0.33])  # (0.30 + 0.26) / 2, ...
    assert mean[1].measured_vx == pytest.approx(0.98) and mean[1].tracking_error == pytest.approx(0.04)
    assert [r.survival for r in mean] == [1.0, 1.0, 0.75]  # seed 1's fall at 1.5 m/s is the pool's
    cheapest = pooled_reference([REFERENCE, REFERENCE_S1], "cheapest")
    assert [(r.cot, r.measured_vx) for r in cheapest] == [(0.26, 0.5), (0.30, 0.96), (0.30, 1.5)]
    # A command one seed lacks is left out; one seed pools to itself.
    assert [r.command_vx for r in pooled_reference([REFERENCE, REFERENCE_S1[:2]])] == [0.5, 1.0]
    assert pooled_reference([REFERENCE], "cheapest") == REFERENCE
    with pytest.raises(ValueError, match="pool 'median' is not one of mean, cheapest"):
        pooled_reference([REFERENCE], "median")


def test_compare_against_the_reference_seeds_pooled(files, tmp_path, capsys):
    policy, reference = files
    seed1 = save_results(tmp_path / "baseline-s1.json", "velocity-s1", REFERENCE_S1)
    argv = ["compare", str(policy), str(reference), "--reference-seeds", str(seed1), "--range", "0.5:0.5"]
    # POLICY's 0.27 at 0.5 m/s: below the mean 0.28 (-3.6 %), above the cheapest seed's 0.26 (+3.8 %).
    assert main([*argv, "--check"]) == 0
    assert "against the mean of 2 seeds of velocity" in capsys.readouterr().out
    assert main([*argv, "--pool", "cheapest", "--check"]) == 1
    assert "above at 0.5 (+3.8 %)" in capsys.readouterr().out
    assert main(["compare", str(policy), str(reference), "--reference-seeds", str(tmp_path / "none")]) == 2
    assert capsys.readouterr().err.startswith(f"aerloco: error: no results file at {tmp_path / 'none'}")


def test_the_pool_choices_are_the_analysis_packages():
    assert tuple(cli_option("compare", "--pool").choices) == POOLS
