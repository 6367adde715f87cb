"""Deterministic evaluation rollouts on the MJX env at fixed forward-speed commands.

Each commanded speed gets `envs_per_speed` envs; commands are never resampled, the curriculum, noise,
pushes and domain randomisation are off (friction at the middle of its training range). An env that
falls is marked and its later steps are ignored.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from aerloco.analysis.report import SpeedResult, speed_result_from_rollout
from aerloco.envs import observations
from aerloco.envs.config import EnvConfig, NoiseConfig
from aerloco.rewards.compose import RewardConfig
from aerloco.rewards.terms import TERMS, energy_reward_of_power
from aerloco.rl.ppo import deterministic_action
from aerloco.robots import RobotModel
from aerloco.tasks import TaskConfig, build_env


@dataclass(frozen=True)
class SpeedRollout:
    """Recorded signals of the envs of one commanded speed; E envs, T control steps."""

    command_vx: float
    contacts: np.ndarray  # [E, T, 4] bool
    base_vx: np.ndarray  # [E, T] m/s, body frame
    mech_power_w: np.ndarray  # [E, T]
    fell: np.ndarray  # [E] bool
    dt_s: float
    qpos: np.ndarray | None = None  # [E, T, nq] for rendering and the time on the joint stops
    energy_reward: np.ndarray | None = None  # [E, T] R_en of each step's mean power, scoring sigmas
    reward: np.ndarray | None = None  # [E, T] the step reward (dt-scaled) of the rollout's reward config
    # term name -> [E, T] dt * w * r of each term the scoring reward weighs (its share of `reward`)
    reward_terms: dict[str, np.ndarray] | None = None
    joint_vel: np.ndarray | None = None  # [E, T, J] rad/s at the end of each control step
    joint_torque: np.ndarray | None = None  # [E, T, J] N m, applied, at the end of each control step
    joint_leg: np.ndarray | None = None  # [J] foot index of the leg each joint moves
    joint_stops_rad: np.ndarray | None = None  # [J, 2] where each range constraint acts; None if off
    qpos_adr: np.ndarray | None = None  # [J] each joint's index in qpos

    def result(self, mass_kg: float, warmup_s: float) -> SpeedResult:
        """`speed_result_from_rollout` of every signal recorded here (those left None are not reported)."""
        return speed_result_from_rollout(
            self.contacts,
            self.base_vx,
            self.mech_power_w,
            mass_kg,
            self.command_vx,
            self.fell,
            self.dt_s,
            warmup_s,
            energy_reward=self.energy_reward,
            reward=self.reward,
            reward_terms=self.reward_terms,
            joint_vel=self.joint_vel,
            joint_torque=self.joint_torque,
            joint_leg=self.joint_leg,
            joint_pos=None if self.qpos is None or self.qpos_adr is None else self.qpos[..., self.qpos_adr],
            joint_stops_rad=self.joint_stops_rad,
        )


def joint_stops_rad(mj_model, joint_ids: np.ndarray) -> np.ndarray | None:
    """[J, 2] the positions, low and high, from which each joint's range constraint acts: its range
    narrowed by its margin (MuJoCo starts a limit constraint `margin` before the end); +-inf for a
    joint without one, None when no joint has one (`env.physics.joint_limits=false`)."""
    limited = mj_model.jnt_limited[joint_ids].astype(bool)
    if not limited.any():
        return None
    margin = mj_model.jnt_margin[joint_ids][:, None]
    stops = mj_model.jnt_range[joint_ids] + np.hstack([margin, -margin])
    return np.where(limited[:, None], stops, [-np.inf, np.inf])


def eval_env_config(env: EnvConfig, num_envs: int, duration_s: float) -> EnvConfig:
    """`env` made deterministic for evaluation: no noise, no pushes or gravity offsets, every randomised
    quantity at its nominal value, commands set per speed and no time-out inside the window."""
    r = env.randomization
    mid_friction = 0.5 * (r.friction[0] + r.friction[1])
    return dataclasses.replace(
        env,
        num_envs=num_envs,
        episode_length_s=duration_s + 10.0,  # no time-out inside the window
        # The commands are set per speed; no sampling share may change the compiled program.
        commands=dataclasses.replace(
            env.commands, resample_time_s=duration_s + 10.0, standing_fraction=0.0, slow_forward_fraction=0.0
        ),
        curriculum=dataclasses.replace(env.curriculum, enabled=False),
        noise=NoiseConfig(enabled=False),
        randomization=dataclasses.replace(
            r,
            friction=(mid_friction, mid_friction),
            added_base_mass_kg=(0.0, 0.0),
            motor_strength=(1.0, 1.0),
            init_yaw_rad=0.0,
            init_base_vel_mps=0.0,
            init_joint_offset_rad=0.0,
            push_enabled=False,
            gravity_offset_mps2=0.0,
            # The joints of the physics config (training's constant unless --set env.physics... changes it).
            joint_damping_nm_s_per_rad=None,
            joint_frictionloss_nm=None,
        ),
    )


def rollout_speeds(
    policy,
    speeds: list[float],
    envs_per_speed: int,
    duration_s: float,
    seed: int = 0,
    reward: RewardConfig | None = None,
) -> tuple[list[SpeedRollout], RobotModel]:
    """Rolls `policy` (an `aerloco.policy.Policy`) at each speed; returns the rollouts and the robot
    model they ran (mass, joint names and limits for the results).

    `reward` scores the rollouts with another task's reward instead of the policy's own (the actions
    do not depend on it): which gait a reward prefers, whichever policy walks it.
    """
    cfg: TaskConfig = policy.cfg
    r = reward or cfg.reward
    n = len(speeds) * envs_per_speed
    env_cfg = eval_env_config(cfg.env, n, duration_s)
    env = build_env(dataclasses.replace(cfg, env=env_cfg))  # scored by `r`, an input of the run
    steps = round(duration_s / env.dt)
    command = jnp.repeat(jnp.asarray(speeds, jnp.float32), envs_per_speed)
    # Network weights, reward weights and speeds are inputs, not constants baked into the program:
    # every policy and scoring reward of one robot and env config then compiles to the same program,
    # which JAX's persistent cache can serve.
    run = jax.jit(functools.partial(_run, env, steps))
    rec, fell = run(policy.params, policy.obs_norm, r.params(), command, jax.random.PRNGKey(seed))
    # Only the terms the scoring reward weighs leave the device.
    rec = rec._replace(terms={n: v for n, v in rec.terms.items() if r.weights.get(n, 0.0) != 0})
    rec, fell = jax.device_get((rec, fell))
    # The power R_en charges: mechanical, plus the copper loss and the filter where the scoring reward
    # has them (`aerloco.rewards.terms.energy_power`).
    power_w = rec.mech_power_w + r.energy_joule_w_per_nm2 * (rec.joint_torque**2).sum(axis=-1)
    r_en = energy_reward_of_power(
        _low_pass(power_w, env.dt, r.energy_power_filter_s),
        rec.base_vx,
        rec.yaw_rate,
        r.energy_sigma_lin,
        r.energy_sigma_ang,
        r.energy_clip_lin_mps,
        r.energy_clip_ang_radps,
    )
    stops = joint_stops_rad(env.robot.mj_model, env.robot.mj_model.actuator_trnid[:, 0])
    out = []
    for i, v in enumerate(speeds):
        sl = slice(i * envs_per_speed, (i + 1) * envs_per_speed)
        per_env = functools.partial(_envs_first, sl=sl)
        out.append(
            SpeedRollout(
                command_vx=float(v),
                contacts=per_env(rec.contacts) > 0.5,
                base_vx=per_env(rec.base_vx),
                mech_power_w=per_env(rec.mech_power_w),
                fell=fell[sl],
                dt_s=env.dt,
                qpos=per_env(rec.qpos),
                energy_reward=per_env(r_en),
                reward=per_env(rec.reward),
                reward_terms={n: per_env(x) for n, x in rec.terms.items()},
                joint_vel=per_env(rec.joint_vel),
                joint_torque=per_env(rec.joint_torque),
                joint_leg=env.robot.joint_leg,
                qpos_adr=env.robot.qpos_adr,
                joint_stops_rad=stops,
            )
        )
    return out, env.robot


def _low_pass(x: np.ndarray, dt_s: float, time_constant_s: float) -> np.ndarray:
    """First-order low-pass filter along axis 0 of `x` [T, ...], started at x[0]: the env's filter on
    the energy term's power over one uninterrupted episode. A time constant of 0 returns `x`."""
    if time_constant_s == 0:
        return x
    keep = np.exp(-dt_s / time_constant_s)
    out = np.empty_like(x)
    out[0] = x[0]
    for t in range(1, len(x)):
        out[t] = keep * out[t - 1] + (1.0 - keep) * x[t]
    return out


def _envs_first(x: np.ndarray, sl: slice) -> np.ndarray:
    """The envs `sl` of a [T, N, ...] record, as [E, T, ...]."""
    return np.swapaxes(x[:, sl], 0, 1)


class _Record(NamedTuple):
    """What `_run` records per control step; T steps, N envs."""

    contacts: jax.Array  # [T, N, 4]
    base_vx: jax.Array  # [T, N] m/s, body frame
    mech_power_w: jax.Array  # [T, N]
    qpos: jax.Array  # [T, N, nq]
    yaw_rate: jax.Array  # [T, N] rad/s, measured, body frame
    reward: jax.Array  # [T, N] step reward
    joint_vel: jax.Array  # [T, N, J] rad/s
    joint_torque: jax.Array  # [T, N, J] N m, applied
    terms: dict[str, jax.Array]  # term name -> [T, N] dt * w * r


def _run(env, steps: int, params, obs_norm, reward, command_vx: jax.Array, key: jax.Array):
    """`steps` control steps of the deterministic policy (`params`, `obs_norm`) at `command_vx` [N],
    scored with `reward` (`RewardParams`). Returns (`_Record`, fell [N] bool)."""
    state = env.reset(key, reward)
    full = jnp.zeros((env.num_envs, 3)).at[:, 0].set(command_vx)
    memory = state.memory._replace(command=full)
    obs = observations.with_command(state.obs, full, env.robot.num_joints, env.cfg.observations)
    state = state._replace(memory=memory, obs=obs)

    def body(carry, _):
        state, fell = carry
        state = env.step(state, deterministic_action(params, obs_norm, state.obs))
        fell = fell | state.terminated
        record = _Record(
            contacts=state.memory.foot_contact,
            base_vx=state.metrics["base_vx"],
            mech_power_w=state.metrics["mech_power_w"],
            qpos=state.data.qpos,
            yaw_rate=state.critic_obs[:, 5],  # the critic's frame is clean and full
            reward=state.reward,
            joint_vel=state.data.qvel[:, env.robot.qvel_adr],
            joint_torque=state.data.actuator_force,
            # Every term, whatever its weight: the weights are inputs, the record's layout is fixed.
            terms={n: state.metrics[f"reward/{n}"] for n in TERMS},
        )
        # A fallen env is reset with a sampled command: pin it back so its (ignored) rollout stays sane.
        state = state._replace(memory=state.memory._replace(command=full))
        return (state, fell), record

    carry = (state, jnp.zeros(env.num_envs, bool))
    (state, fell), record = jax.lax.scan(body, carry, None, steps)
    return record, fell
