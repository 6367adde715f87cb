"""Every registered task builds, resets and steps without non-finite values; overrides and presets."""

from dataclasses import replace
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aerloco.analysis.rollout import rollout_speeds
from aerloco.config import ConfigError, apply_overrides, valid_keys
from aerloco.envs.observations import critic_size, policy_size
from aerloco.policy import Policy
from aerloco.policy import _template as policy_template
from aerloco.robots import ROBOTS, build_model
from aerloco.runner import load_config
from aerloco.tasks import TASKS, make_task
from conftest import SHIPPED_ROLLOUT, cli_option

POLICIES = Path(__file__).resolve().parents[1] / "policies"


@pytest.mark.parametrize("task", sorted(TASKS))
def test_task_stands_four_seconds_under_zero_actions(task):
    cfg = make_task(task)
    critic = critic_size(12, len(ROBOTS[cfg.robot].foot_geoms))
    saved = policy_template(cfg, policy_size(12), critic, 12)  # what load_policy fills from a file
    zero = Policy(cfg, jax.tree.map(jnp.zeros_like, saved["params"]), saved["obs_norm"], Path(task), 0)
    # The shipped-policy test's program: the reward weights are inputs, so every task of a robot shares it.
    (r,), robot = rollout_speeds(zero, **SHIPPED_ROLLOUT)
    assert r.qpos.shape == (2, 200, 19) and robot.total_mass_kg > 10.0
    assert r.joint_vel.shape == r.joint_torque.shape == (2, 200, 12)
    for name in ("qpos", "base_vx", "mech_power_w", "reward", "energy_reward"):
        assert np.isfinite(getattr(r, name)).all(), name
    assert not r.fell.any() and r.contacts[:, -1].all()  # all four feet down at the end
    assert (r.reward > 0).any()


def test_overrides_reach_nested_fields_and_keep_types():
    cfg = apply_overrides(
        make_task("go2-aer", "paper"),
        ["ppo.learning_rate=5e-4", "env.commands.lin_vel_x_mps=[0, 2]", "reward.weights.energy_adaptive=1"],
    )
    assert cfg.ppo.learning_rate == 5e-4
    assert cfg.env.commands.lin_vel_x_mps == (0.0, 2.0)
    assert cfg.reward.weights["energy_adaptive"] == 1.0 and isinstance(
        cfg.reward.weights["energy_adaptive"], float
    )
    assert "env.physics.solver_iterations" in valid_keys(cfg)


def test_a_related_pair_of_overrides_passes_in_either_order_and_is_checked_at_the_end():
    low, high = "env.commands.slow_forward_min_mps=1.75", "env.commands.slow_forward_max_mps=2.5"
    for order in ([low, high], [high, low]):  # min 1.75 is above the default max of 1.0 until max is set
        commands = apply_overrides(make_task("go2-aer"), order).env.commands
        assert (commands.slow_forward_min_mps, commands.slow_forward_max_mps) == (1.75, 2.5)
    back = "env.commands.slow_forward_max_mps=1.5"
    with pytest.raises(ConfigError) as err:
        apply_overrides(make_task("go2-aer"), [high, low, back, "ppo.learning_rate=5e-4"])
    assert str(err.value) == (
        f"{high}, {low}, {back}: commands.slow_forward_min_mps and slow_forward_max_mps must satisfy"
        " 0 <= min < max, got 1.75 and 1.5"
    )  # the overrides under the failing env config, not the PPO one


def test_each_task_simulates_with_its_robots_newton_iterations():
    iterations = {task: make_task(task).env.physics.solver_iterations for task in TASKS}
    # ANYmal C's foot contacts need 8 to converge (benchmarks/NOTES.md #22); the others 4 (#14).
    assert iterations == {
        "go2-aer": 4, "go2-velocity": 4, "go1-aer": 4, "go1-velocity": 4,
        "anymal-c-aer": 8, "anymal-c-velocity": 8,
    }  # fmt: skip
    cfg = apply_overrides(make_task("anymal-c-velocity"), ["env.physics.solver_iterations=4"])
    assert build_model(ROBOTS[cfg.robot], cfg.env.physics).mj_model.opt.iterations == 4


def test_go2_tasks_line_search_three_steps_and_shipped_configs_keep_six():
    steps = {task: make_task(task).env.physics.line_search_iterations for task in TASKS}
    # 3 only where a policy trained with it was checked against one at MuJoCo's 6 (NOTES #58).
    assert steps == {
        "go2-aer": 3, "go2-velocity": 3, "go1-aer": 6, "go1-velocity": 6,
        "anymal-c-aer": 6, "anymal-c-velocity": 6,
    }  # fmt: skip
    assert build_model(ROBOTS["go2"], make_task("go2-aer").env.physics).mj_model.opt.ls_iterations == 3
    # Trained before the change, the shipped policy is evaluated in the physics it was trained in.
    assert load_config(POLICIES / "go2-aer-seed" / "config.yaml").env.physics.line_search_iterations == 6


def test_go1_tasks_halve_the_hip_action_scale_and_older_configs_keep_one(tmp_path):
    factors = {task: make_task(task).env.hip_action_scale_factor for task in TASKS}
    assert factors == {
        "go2-aer": 1.0, "go2-velocity": 1.0, "go1-aer": 0.5, "go1-velocity": 0.5,
        "anymal-c-aer": 1.0, "anymal-c-velocity": 1.0,
    }  # fmt: skip
    # A config written before the field existed trained every joint at one scale (the first shipped Go1
    # pair did): it loads as 1.0, not as the Go1 task's 0.5.
    halved = (POLICIES / "go1-aer-hip-half" / "config.yaml").read_text()
    older = tmp_path / "config.yaml"
    older.write_text(halved.replace("  hip_action_scale_factor: 0.5\n", ""))
    assert "hip_action_scale_factor" not in older.read_text()
    assert load_config(older).env.hip_action_scale_factor == 1.0


def test_each_robot_gets_its_own_isaac_lab_velocity_weights():
    go2, go1 = make_task("go2-velocity").reward.weights, make_task("go1-velocity").reward.weights
    anymal = make_task("anymal-c-velocity", "energy-1e-3").reward.weights
    assert go1 == go2 and go2["joint_torques_l2"] == -2e-4 and go2["track_lin_vel_xy_exp"] == 1.5
    # Isaac Lab's base velocity rewards with AnymalCFlatEnvCfg's overrides: torques -2.5e-5, air time
    # 0.5, orientation -5; tracking 1.0 / 0.5.
    assert anymal["joint_torques_l2"] == -2.5e-5 and anymal["feet_air_time_sum"] == 0.5
    assert anymal["flat_orientation_l2"] == -5.0 and anymal["track_lin_vel_xy_exp"] == 1.0
    assert anymal["mech_power_l1"] == -1e-3 and "mech_power_l1" not in go2
    # legged_gym's only_positive_rewards for the ANYmal baseline only (NOTES #17).
    clipped = {t: make_task(t).reward.clip_negative_total for t in ("go2-velocity", "anymal-c-velocity")}
    assert clipped == {"go2-velocity": False, "anymal-c-velocity": True}


def test_only_the_floored_anymal_baseline_starts_at_half_the_action_std():
    stds = {task: make_task(task).ppo.init_noise_std for task in TASKS}
    # At std 1 its floored reward is 0 in almost every step and PPO never learns (NOTES #22, #54).
    assert stds == {
        "go2-aer": 1.0, "go2-velocity": 1.0, "go1-aer": 1.0, "go1-velocity": 1.0,
        "anymal-c-aer": 1.0, "anymal-c-velocity": 0.5,
    }  # fmt: skip
    cfg = apply_overrides(make_task("anymal-c-velocity"), ["ppo.init_noise_std=1.0"])
    assert cfg.ppo.init_noise_std == 1.0


def test_the_variant_preset_is_the_seed_preset_with_the_shipped_variants_four_overrides():
    # The command every `go2-aer-seed-sigma150-energy2.5-slow-share*` policy was trained with (NOTES #70).
    shipped = apply_overrides(
        make_task("go2-aer", "seed"),
        [
            "reward.energy_sigma_lin=150",
            "reward.weights.energy_adaptive=2.5",
            "env.commands.slow_forward_fraction=0.3",
            "env.commands.slow_forward_max_mps=1.0",
        ],
    )
    variant = make_task("go2-aer", "variant")
    assert variant.preset == "variant" and variant.reward.weights["energy_adaptive"] == 2.5
    assert replace(variant, preset="seed") == shipped  # every other field, task and robot included
    assert make_task("go2-aer", "seed").env.commands.slow_forward_fraction == 0.0  # seed keeps none


def test_the_train_help_names_every_registered_preset():
    # cli.py writes the --preset help by hand, so that `aerloco --help` need not import jax to list them.
    help_text = cli_option("train", "--preset").help
    for preset in {p for _, _, allowed, _ in TASKS.values() for p in allowed}:
        assert preset in help_text, preset
