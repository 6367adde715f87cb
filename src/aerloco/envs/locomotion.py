"""The batched velocity-tracking env on MJX: `reset(key) -> EnvState`, `step(state, action) -> EnvState`.

Every per-env function here works on one env and is `vmap`ped over the batch; the command ranges are
the one leaf shared by all envs, so the curriculum can move them. Finished envs reset inside `step`;
an env whose physics goes non-finite is reset too and counted in `metrics["nonfinite"]`.
"""

from __future__ import annotations

import copy
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from aerloco.envs import commands, observations
from aerloco.envs.config import EnvConfig
from aerloco.envs.geometry import lowest_point_z
from aerloco.rewards.compose import RewardConfig, RewardParams, reward_and_terms
from aerloco.rewards.terms import TERMS, RewardInputs, energy_power
from aerloco.robots.spec import RobotModel


class Memory(NamedTuple):
    """Per-env memory carried between control steps; every leaf has a leading env axis."""

    key: jax.Array  # [2] uint32
    command: jax.Array  # [3]
    command_timer: jax.Array  # [] int32 control steps until resampling
    step_count: jax.Array  # [] int32 control steps since reset
    last_action: jax.Array  # [J]
    last_last_action: jax.Array  # [J]
    last_joint_vel: jax.Array  # [J]
    foot_air_time_s: jax.Array  # [F] time since lift-off
    foot_contact: jax.Array  # [F] float 0/1
    foot_pos: jax.Array  # [F, 3] world, for the slip velocity
    friction: jax.Array  # []
    added_mass_kg: jax.Array  # []
    motor_strength: jax.Array  # []
    joint_damping: jax.Array  # [] N m s/rad, every actuated joint
    joint_frictionloss: jax.Array  # [] N m
    push_timer: jax.Array  # [] int32
    gravity_offset: jax.Array  # [3] m/s^2, world frame
    gravity_timer: jax.Array  # [] int32 control steps until it is redrawn
    energy_power_w: jax.Array  # [] W, the (filtered) power the energy term charged last step; -1: none yet


class EnvState(NamedTuple):
    data: mjx.Data  # [N] physics state
    obs: jax.Array  # [N, H * D] policy observation: H frames of D (48 by default), oldest first
    critic_obs: jax.Array  # [N, 56]
    reward: jax.Array  # [N]
    terminated: jax.Array  # [N] bool: failure (no bootstrap)
    time_out: jax.Array  # [N] bool: time limit reached
    metrics: dict[str, jax.Array]  # name -> [N] per-step values
    memory: Memory
    command_ranges: jax.Array  # [3, 2], shared by all envs
    reward_params: RewardParams  # scalars, shared by all envs


class LocomotionEnv:
    """Velocity tracking for one robot; `num_envs` envs in one batch."""

    def __init__(self, robot: RobotModel, cfg: EnvConfig, reward: RewardConfig):
        self.robot, self.cfg, self.reward_cfg = robot, cfg, reward
        m = _with_frictionloss_rows(robot, cfg.randomization.joint_frictionloss_nm)
        self.mj_model = m
        self.mx = mjx.put_model(m)
        self.num_envs = cfg.num_envs
        self.action_size = robot.num_joints
        self.obs_size = observations.policy_size(robot.num_joints, cfg.observations)
        self.critic_obs_size = observations.critic_size(robot.num_joints, len(robot.foot_geom_ids))
        self.episode_length = cfg.episode_length_steps
        self.dt = cfg.control_dt_s
        self._default_q = jnp.asarray(robot.default_joint_pos_rad, jnp.float32)
        self._action_scale = jnp.asarray(robot.action_scale_rad(cfg.hip_action_scale_factor), jnp.float32)
        self._qpos_adr, self._qvel_adr = jnp.asarray(robot.qpos_adr), jnp.asarray(robot.qvel_adr)
        self._foot_body = m.geom_bodyid[robot.foot_geom_ids]
        r, dof = cfg.randomization, robot.qvel_adr[0]
        self._damping_bounds = r.joint_damping_nm_s_per_rad or (float(m.dof_damping[dof]),) * 2
        self._frictionloss_bounds = r.joint_frictionloss_nm or (float(m.dof_frictionloss[dof]),) * 2
        self._init_data = self._standing_data()

    # ---- construction -------------------------------------------------------------------------------

    def _standing_data(self) -> mjx.Data:
        """The standing pose with the feet 5 mm above the floor, kinematics computed."""
        m = self.mj_model
        d = mujoco.MjData(m)
        d.qpos[:] = m.qpos0
        d.qpos[2] = 0.5
        d.qpos[self.robot.qpos_adr] = self.robot.default_joint_pos_rad
        mujoco.mj_kinematics(m, d)
        foot = self.robot.foot_geom_ids
        clearance = d.geom_xpos[foot, 2].min() - self.robot.foot_radius_m.max()
        d.qpos[2] += 0.005 - clearance
        d.ctrl[:] = self.robot.default_joint_pos_rad
        d.act[:] = d.ctrl[: m.na]  # a lagged servo (physics.actuator_lag_s) starts at its target
        mujoco.mj_forward(m, d)
        return mjx.put_data(m, d)

    # ---- public API ---------------------------------------------------------------------------------

    def reset(self, key: jax.Array, reward: RewardParams | None = None) -> EnvState:
        """All `num_envs` envs at their initial state; `reward` replaces the env's own reward config
        (pass it as an input of a jitted caller, so the program does not depend on the weights)."""
        reward = self.reward_cfg.params() if reward is None else reward
        ranges = commands.initial_ranges(self.cfg.commands)
        keys = jax.random.split(key, self.num_envs)
        data, memory = jax.vmap(self._reset_one, in_axes=(0, None))(keys, ranges)
        frame, critic = jax.vmap(self._observe)(data, memory)
        obs = jnp.tile(frame, (1, self.cfg.observations.history_steps))
        zeros = jnp.zeros(self.num_envs)
        metrics = {k: zeros for k in self.metric_names()}
        false = jnp.zeros(self.num_envs, bool)
        return EnvState(data, obs, critic, zeros, false, false, metrics, memory, ranges, reward)

    def with_random_episode_progress(self, state: EnvState, key: jax.Array) -> EnvState:
        """`state` with each env's step count drawn from {0, ..., episode_length - 1}, as rsl_rl's
        `init_at_random_ep_len`: time-outs then spread over the episode instead of every env of a fresh
        (or resumed) batch resetting in the same step, one episode length apart."""
        steps = jax.random.randint(key, (self.num_envs,), 0, self.episode_length, jnp.int32)
        return state._replace(memory=state.memory._replace(step_count=steps))

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """One control step of every env; `action` [N, J]. Finished envs come back reset."""
        out = jax.vmap(self._step_one, in_axes=(0, 0, 0, 0, None, None))(
            state.data, state.memory, state.obs, action, state.command_ranges, state.reward_params
        )
        data, memory, obs, critic, reward, terminated, time_out, metrics = out
        return state._replace(
            data=data,
            obs=obs,
            critic_obs=critic,
            reward=reward,
            terminated=terminated,
            time_out=time_out,
            metrics=metrics,
            memory=memory,
        )

    def metric_names(self) -> list[str]:
        # Every term, whatever its weight: the weights are inputs, the metric names are fixed.
        return [f"reward/{n}" for n in TERMS] + [
            "track_lin_vel_error",
            "track_ang_vel_error",
            "mech_power_w",
            "command_vx",
            "base_vx",
            "undesired_contacts",
            "base_contact",
            "nonfinite",
        ]

    # ---- one env ------------------------------------------------------------------------------------

    def _reset_one(self, key: jax.Array, ranges: jax.Array) -> tuple[mjx.Data, Memory]:
        r = self.cfg.randomization
        keys = jax.random.split(key, 9)
        d = self._init_data
        yaw = jax.random.uniform(keys[0], (), minval=-r.init_yaw_rad, maxval=r.init_yaw_rad)
        quat = jnp.array([jnp.cos(yaw / 2), 0.0, 0.0, jnp.sin(yaw / 2)])
        joint = self._default_q + jax.random.uniform(
            keys[1], self._default_q.shape, minval=-r.init_joint_offset_rad, maxval=r.init_joint_offset_rad
        )
        qpos = d.qpos.at[3:7].set(quat).at[self._qpos_adr].set(joint)
        base_vel = jax.random.uniform(keys[2], (6,), minval=-r.init_base_vel_mps, maxval=r.init_base_vel_mps)
        qvel = jnp.zeros_like(d.qvel).at[:6].set(base_vel)
        data = d.replace(
            qpos=qpos,
            qvel=qvel,
            ctrl=joint,
            act=joint[: d.act.shape[0]],
            qacc_warmstart=jnp.zeros_like(d.qacc_warmstart),
        )
        j, f = self.action_size, len(self.robot.foot_geom_ids)
        memory = Memory(
            key=keys[3],
            command=commands.sample_command(keys[4], ranges, self.cfg.commands),
            command_timer=jnp.int32(round(self.cfg.commands.resample_time_s / self.dt)),
            step_count=jnp.int32(0),
            last_action=jnp.zeros(j),
            last_last_action=jnp.zeros(j),
            last_joint_vel=jnp.zeros(j),
            foot_air_time_s=jnp.zeros(f),
            foot_contact=jnp.ones(f),
            foot_pos=d.geom_xpos[self.robot.foot_geom_ids],
            friction=_uniform(keys[5], r.friction),
            added_mass_kg=_uniform(keys[6], r.added_base_mass_kg),
            motor_strength=_uniform(keys[7], r.motor_strength),
            joint_damping=_uniform(jax.random.fold_in(keys[8], 0), self._damping_bounds),
            joint_frictionloss=_uniform(jax.random.fold_in(keys[8], 1), self._frictionloss_bounds),
            push_timer=jnp.int32(round(r.push_interval_s / self.dt)),
            gravity_offset=self._gravity_offset(jax.random.fold_in(keys[8], 2)),
            gravity_timer=jnp.int32(round(r.gravity_interval_s / self.dt)),
            energy_power_w=jnp.float32(-1.0),
        )
        return data, memory

    def _gravity_offset(self, key: jax.Array) -> jax.Array:
        g = self.cfg.randomization.gravity_offset_mps2
        return jax.random.uniform(key, (3,), minval=-g, maxval=g)

    def _model_for(self, memory: Memory) -> mjx.Model:
        """The shared model with this env's friction, base mass, motor strength and, where randomised,
        joint damping, friction loss and gravity."""
        mx, rb, r = self.mx, self.robot, self.cfg.randomization
        feet = jnp.asarray(rb.foot_geom_ids)
        s = memory.motor_strength
        fields = {
            "geom_friction": mx.geom_friction.at[feet, 0].set(memory.friction),
            "body_mass": mx.body_mass.at[rb.base_body_id].add(memory.added_mass_kg),
            "actuator_gainprm": mx.actuator_gainprm.at[:, 0].multiply(s),
            "actuator_biasprm": mx.actuator_biasprm.at[:, 1:3].multiply(s),
            "actuator_forcerange": mx.actuator_forcerange * s,
        }
        # Only when randomised: otherwise the model, and so the physics, is exactly what earlier runs had.
        if r.joint_damping_nm_s_per_rad is not None:
            fields["dof_damping"] = mx.dof_damping.at[self._qvel_adr].set(memory.joint_damping)
        if r.joint_frictionloss_nm is not None:
            fields["dof_frictionloss"] = mx.dof_frictionloss.at[self._qvel_adr].set(memory.joint_frictionloss)
        if r.gravity_offset_mps2 > 0:
            fields["opt.gravity"] = mx.opt.gravity + memory.gravity_offset
        return mx.tree_replace(fields)

    def _physics(self, m: mjx.Model, data: mjx.Data, target: jax.Array) -> tuple[mjx.Data, jax.Array]:
        """`decimation` physics steps towards joint targets; returns data and mean sum|tau qdot| (W)."""

        def substep(d, _):
            d = mjx.step(m, d)
            power = jnp.abs(d.actuator_force * d.qvel[self._qvel_adr]).sum()
            return d, power

        data = data.replace(ctrl=target)
        # GPUs multiply float32 matrices in TF32 by default; the constraint solver then diverges for a few
        # envs in thousands (seen on an H200 in the first iteration). Full float32 for the physics only.
        with jax.default_matmul_precision("float32"):
            data, power = jax.lax.scan(substep, data, None, length=self.cfg.decimation)
        return data, power.mean()

    def _step_one(self, data, memory: Memory, obs, action, ranges, reward_params: RewardParams):
        action = jnp.where(jnp.isfinite(action), action, 0.0)
        m = self._model_for(memory)
        data = self._maybe_push(data, memory)
        data, power = self._physics(m, data, self._default_q + self._action_scale * action)
        finite = _physics_ok(data)
        contact, first_contact, air_time, air_now = self._feet(data, memory)
        base_contact, undesired = self._body_contacts(data)
        inputs = self._reward_inputs(
            data,
            memory,
            action,
            contact,
            first_contact,
            air_time,
            undesired,
            reward_params.soft_joint_limit_factor,
        )
        reward, contributions = reward_and_terms(reward_params, inputs, self.dt)
        memory = memory._replace(
            energy_power_w=energy_power(
                inputs, reward_params.energy_joule_w_per_nm2, reward_params.energy_power_filter_s
            )
        )
        step_count = memory.step_count + 1
        terminated = base_contact | ~finite
        time_out = (step_count >= self.episode_length) & ~terminated
        memory = self._advance_memory(data, memory, action, inputs, contact, air_now, step_count, ranges)
        metrics = self._metrics(inputs, contributions, power, undesired, base_contact, finite)
        metrics = {k: jnp.where(finite, v, 0.0) for k, v in metrics.items()} | {
            "nonfinite": (~finite).astype(jnp.float32)
        }
        reward = jnp.where(finite, reward, 0.0)
        data, memory = self._reset_where(terminated | time_out, data, memory, ranges)
        frame, critic = self._observe(data, memory)
        if self.cfg.observations.history_steps > 1:
            obs = observations.stack_history(obs, frame, terminated | time_out)
        else:
            obs = frame
        return data, memory, obs, critic, reward, terminated, time_out, metrics

    def _maybe_push(self, data: mjx.Data, memory: Memory) -> mjx.Data:
        r = self.cfg.randomization
        if not r.push_enabled:
            return data
        kick = jax.random.uniform(
            jax.random.fold_in(memory.key, 1), (2,), minval=-r.push_vel_mps, maxval=r.push_vel_mps
        )
        qvel = jnp.where(memory.push_timer <= 0, data.qvel.at[:2].add(kick), data.qvel)
        return data.replace(qvel=qvel)

    def _feet(self, data: mjx.Data, memory: Memory):
        """Stance from sphere clearance; air time bookkeeping as Isaac Lab's contact sensor does it."""
        rb = self.robot
        bottom = data.geom_xpos[rb.foot_geom_ids, 2] - jnp.asarray(rb.foot_radius_m)
        contact = (bottom < self.cfg.foot_contact_height_m).astype(jnp.float32)
        first_contact = contact * (1.0 - memory.foot_contact)
        air_time = memory.foot_air_time_s + self.dt
        air_now = jnp.where(contact > 0, 0.0, air_time)
        return contact, first_contact, air_time, air_now

    def _body_contacts(self, data: mjx.Data) -> tuple[jax.Array, jax.Array]:
        """(trunk touches the floor, number of undesired bodies touching the floor)."""
        m, rb, h = self.mj_model, self.robot, self.cfg.body_contact_height_m

        def touching(ids):
            z = lowest_point_z(data.geom_xpos[ids], data.geom_xmat[ids], m.geom_size[ids], m.geom_type[ids])
            return z < h

        base_contact = touching(rb.trunk_geom_ids).any()
        per_body = jax.ops.segment_max(
            touching(rb.undesired_geom_ids).astype(jnp.float32),
            rb.undesired_geom_group,
            rb.num_undesired_bodies,
        )
        return base_contact, per_body.sum()

    def _reward_inputs(
        self, data, memory, action, contact, first_contact, air_time, undesired, limit_factor
    ) -> RewardInputs:
        rb = self.robot
        base = observations.base_state(data)
        foot_pos = data.geom_xpos[rb.foot_geom_ids]
        return RewardInputs(
            base_lin_vel_b=base.lin_vel_b,
            base_ang_vel_b=base.ang_vel_b,
            projected_gravity=base.gravity_b,
            command=memory.command,
            joint_pos=data.qpos[self._qpos_adr],
            joint_vel=data.qvel[self._qvel_adr],
            joint_vel_prev=memory.last_joint_vel,
            joint_torque=data.actuator_force,
            joint_pos_limits=_soft_limits(rb.joint_range_rad, limit_factor),
            action=action,
            last_action=memory.last_action,
            last_last_action=memory.last_last_action,
            foot_contact=contact,
            foot_first_contact=first_contact,
            foot_air_time_s=air_time,
            # The remembered positions of a fresh episode belong to the unrotated template pose.
            foot_vel_xy=jnp.where(memory.step_count > 0, (foot_pos - memory.foot_pos)[:, :2] / self.dt, 0.0),
            undesired_contacts=undesired,
            step_count=memory.step_count,
            energy_power_prev_w=memory.energy_power_w,
            dt_s=self.dt,
            action_scale_rad=self._action_scale,
        )

    def _advance_memory(
        self, data, memory: Memory, action, inputs, contact, air_now, step_count, ranges
    ) -> Memory:
        key, k_cmd = jax.random.split(memory.key)
        resample = memory.command_timer <= 1
        new_cmd = commands.sample_command(k_cmd, ranges, self.cfg.commands)
        period = jnp.int32(round(self.cfg.commands.resample_time_s / self.dt))
        push_period = jnp.int32(round(self.cfg.randomization.push_interval_s / self.dt))
        gravity_offset, gravity_timer = self._advance_gravity(memory)
        return memory._replace(
            key=key,
            command=jnp.where(resample, new_cmd, memory.command),
            command_timer=jnp.where(resample, period, memory.command_timer - 1),
            step_count=step_count,
            last_action=action,
            last_last_action=memory.last_action,
            last_joint_vel=inputs.joint_vel,
            foot_air_time_s=air_now,
            foot_contact=contact,
            foot_pos=data.geom_xpos[self.robot.foot_geom_ids],
            push_timer=jnp.where(memory.push_timer <= 0, push_period, memory.push_timer - 1),
            gravity_offset=gravity_offset,
            gravity_timer=gravity_timer,
        )

    def _advance_gravity(self, memory: Memory) -> tuple[jax.Array, jax.Array]:
        """(offset [3], timer []) one control step on: the offset is redrawn when its timer runs out."""
        if not self.cfg.randomization.gravity_offset_mps2 > 0:  # off: no draw in every step
            return memory.gravity_offset, memory.gravity_timer
        redraw = memory.gravity_timer <= 1
        period = jnp.int32(round(self.cfg.randomization.gravity_interval_s / self.dt))
        offset = self._gravity_offset(jax.random.fold_in(memory.key, 3))
        return (
            jnp.where(redraw, offset, memory.gravity_offset),
            jnp.where(redraw, period, memory.gravity_timer - 1),
        )

    def _metrics(self, x: RewardInputs, contributions, power, undesired, base_contact, finite) -> dict:
        err_xy = jnp.linalg.norm(x.command[:2] - x.base_lin_vel_b[:2])
        return {f"reward/{k}": v for k, v in contributions.items()} | {
            "track_lin_vel_error": err_xy,
            "track_ang_vel_error": jnp.abs(x.command[2] - x.base_ang_vel_b[2]),
            "mech_power_w": power,
            "command_vx": x.command[0],
            "base_vx": x.base_lin_vel_b[0],
            "undesired_contacts": undesired,
            "base_contact": base_contact.astype(jnp.float32),
        }

    def _reset_where(self, done, data, memory: Memory, ranges) -> tuple[mjx.Data, Memory]:
        new_data, new_memory = self._reset_one(jax.random.fold_in(memory.key, 7), ranges)
        pick = lambda new, old: jnp.where(done, new, old)  # noqa: E731
        return jax.tree.map(pick, new_data, data), jax.tree.map(pick, new_memory, memory)

    def _observe(self, data: mjx.Data, memory: Memory) -> tuple[jax.Array, jax.Array]:
        return observations.observe(self, data, memory)


MAX_PLAUSIBLE_QVEL = 1e3  # rad/s or m/s: far beyond any motor; larger means the solver diverged


def _physics_ok(data: mjx.Data) -> jax.Array:
    """False for a non-finite or diverged state (huge but finite velocities poison the batch too)."""
    finite = jnp.isfinite(data.qpos).all() & jnp.isfinite(data.qvel).all()
    return finite & (jnp.abs(data.qvel) < MAX_PLAUSIBLE_QVEL).all()


def _with_frictionloss_rows(robot: RobotModel, bounds: tuple[float, float] | None) -> mujoco.MjModel:
    """The robot's model, copied with friction loss on its actuated joints where `bounds` may draw some:
    MJX sizes its constraint rows from which dofs have friction loss when the model is put on the
    device, so a joint compiled without any would ignore the per-env value."""
    m = robot.mj_model
    if bounds is None or bounds[1] <= 0 or (m.dof_frictionloss[robot.qvel_adr] > 0).all():
        return m
    m = copy.deepcopy(m)
    m.dof_frictionloss[robot.qvel_adr] = bounds[1]
    return m


def _uniform(key: jax.Array, bounds: tuple[float, float]) -> jax.Array:
    return jax.random.uniform(key, (), minval=bounds[0], maxval=bounds[1])


def _soft_limits(joint_range: np.ndarray, factor: jax.Array) -> jax.Array:
    """[J, 2] limits shrunk about their midpoint to `factor` of the range."""
    mid, half = joint_range.mean(axis=1), 0.5 * (joint_range[:, 1] - joint_range[:, 0])
    return jnp.stack([mid - factor * half, mid + factor * half], axis=1).astype(jnp.float32)
