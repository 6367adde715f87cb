"""Cost of transport arithmetic and per-speed summaries on hand-made trajectories."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from aerloco.analysis.cot import MIN_SPEED_MPS, cost_of_transport, summarise_speed_run

MASS_KG = 15.0
# Hand-made trajectory, 4 steps: mean power 1000 / 4 = 250 W, mean speed 2.0 / 4 = 0.5 m/s.
POWER_W = np.array([100.0, 200.0, 300.0, 400.0])
VEL_MPS = np.array([0.4, 0.6, 0.5, 0.5])
# CoT = 250 / (15 * 9.81 * 0.5) = 250 / 73.575 = 3.397893306150187
COT_GOLDEN = 3.397893306150187


def test_cot_hand_made_trajectory() -> None:
    assert cost_of_transport(POWER_W, VEL_MPS, MASS_KG) == pytest.approx(COT_GOLDEN, rel=1e-12)


def test_cot_is_ratio_of_means_not_mean_of_ratios() -> None:
    # P = 100 W at 0.25 m/s then at 0.75 m/s. Ratio of means: 100 / (15 * 9.81 * 0.5) = 1.35915732246;
    # the mean of instantaneous ratios would be (400 + 133.33) / 2 / (15 * 9.81) = 1.81220976328.
    cot = cost_of_transport([100.0, 100.0], [0.25, 0.75], MASS_KG)
    assert cot == pytest.approx(1.3591573224600746, rel=1e-12)


def test_cot_uses_g() -> None:
    # Same trajectory on the Moon (g = 1.62): 250 / (15 * 1.62 * 0.5) = 20.5761316872.
    assert cost_of_transport(POWER_W, VEL_MPS, MASS_KG, g=1.62) == pytest.approx(
        20.576131687242796, rel=1e-12
    )


def test_cot_backward_equals_forward() -> None:
    assert cost_of_transport(POWER_W, -VEL_MPS, MASS_KG) == pytest.approx(COT_GOLDEN, rel=1e-12)


@pytest.mark.parametrize("speed_mps", [0.0, 1e-9, MIN_SPEED_MPS * 0.99, math.nan])
def test_cot_near_zero_speed_is_nan_without_warning(speed_mps: float) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert math.isnan(cost_of_transport(POWER_W, np.full(4, speed_mps), MASS_KG))


def test_cot_just_above_guard_is_finite() -> None:
    # 250 / (15 * 9.81 * 0.05) = 33.9789330615
    assert cost_of_transport(POWER_W, np.full(4, MIN_SPEED_MPS), MASS_KG) == pytest.approx(33.97893306150187)


def test_cot_pools_envs() -> None:
    # [E=2, T=2]: mean power (100 + 300 + 200 + 400) / 4 = 250 W, mean speed (0.4 + 0.6 + 0.5 + 0.5) / 4.
    cot = cost_of_transport(POWER_W.reshape(2, 2), VEL_MPS.reshape(2, 2), MASS_KG)
    assert cot == pytest.approx(COT_GOLDEN, rel=1e-12)


@pytest.mark.parametrize("mass_kg", [0.0, -1.0])
def test_cot_rejects_bad_mass(mass_kg: float) -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        cost_of_transport(POWER_W, VEL_MPS, mass_kg)


def test_summary_single_env() -> None:
    s = summarise_speed_run(VEL_MPS, POWER_W, MASS_KG, command_vx=0.5)
    assert s.command_vx == 0.5
    assert s.measured_vx == pytest.approx(0.5, rel=1e-12)
    # |v - 0.5| = 0.1, 0.1, 0, 0 -> 0.05 m/s
    assert s.tracking_error == pytest.approx(0.05, rel=1e-12)
    assert s.mean_power_w == pytest.approx(250.0, rel=1e-12)
    assert s.cot == pytest.approx(COT_GOLDEN, rel=1e-12)
    assert s.survival == 1.0
    assert (s.n_envs, s.n_envs_used) == (1, 1)


def test_summary_excludes_fallen_envs() -> None:
    # Env 1 fell and logged garbage (5 m/s, 10 kW): the metrics must be env 0's alone.
    vel = np.stack([VEL_MPS, np.full(4, 5.0)])
    power = np.stack([POWER_W, np.full(4, 1e4)])
    s = summarise_speed_run(vel, power, MASS_KG, command_vx=0.5, fell=np.array([False, True]))
    assert s.measured_vx == pytest.approx(0.5, rel=1e-12)
    assert s.mean_power_w == pytest.approx(250.0, rel=1e-12)
    assert s.cot == pytest.approx(COT_GOLDEN, rel=1e-12)
    assert s.survival == 0.5
    assert (s.n_envs, s.n_envs_used) == (2, 1)


def test_summary_all_fallen_uses_every_env() -> None:
    vel = np.stack([VEL_MPS, np.full(4, 5.0)])
    power = np.stack([POWER_W, np.full(4, 1e4)])
    s = summarise_speed_run(vel, power, MASS_KG, command_vx=0.5, fell=True)
    # Mean over all 8 samples: (2.0 + 20.0) / 8 = 2.75 m/s.
    assert s.measured_vx == pytest.approx(2.75, rel=1e-12)
    assert s.survival == 0.0
    assert s.n_envs_used == 2


def test_summary_standing_command_has_nan_cot() -> None:
    s = summarise_speed_run(np.zeros(4), POWER_W, MASS_KG, command_vx=0.0)
    assert math.isnan(s.cot)
    assert s.tracking_error == 0.0


def test_summary_shape_checks() -> None:
    with pytest.raises(ValueError, match="differ in shape"):
        summarise_speed_run(VEL_MPS, POWER_W[:3], MASS_KG, command_vx=0.5)
    with pytest.raises(ValueError, match="fell"):
        summarise_speed_run(VEL_MPS.reshape(2, 2), POWER_W.reshape(2, 2), MASS_KG, 0.5, fell=[False] * 3)
