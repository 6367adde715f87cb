"""Every registered task builds, resets and steps without non-finite values (one small batch each)."""

import dataclasses

import jax
import jax.numpy as jnp
import pytest

from aerloco.config import apply_overrides, valid_keys
from aerloco.tasks import TASKS, build_env, make_task


@pytest.mark.parametrize("task", sorted(TASKS))
def test_task_steps_without_nans(task):
    cfg = make_task(task)
    env = build_env(dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, num_envs=2)))
    state = env.reset(jax.random.PRNGKey(0))
    state = jax.jit(env.step)(state, 0.3 * jnp.ones((2, env.action_size)))
    assert state.obs.shape == (2, 48) and state.critic_obs.shape == (2, 56)
    for leaf in (state.obs, state.critic_obs, state.reward, *state.metrics.values()):
        assert bool(jnp.isfinite(leaf).all())
    assert not bool(state.terminated.any())
    assert env.robot.total_mass_kg > 10.0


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
