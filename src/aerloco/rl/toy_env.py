"""A tiny ``VecEnv``: a 1-D point mass that must track a random target velocity.

For tests and smoke runs of the trainer (it compiles in seconds on CPU); not a locomotion benchmark.
Dynamics per control step: ``vel += accel_gain * action``.
Reward ``exp(-tracking_sharpness * (vel - target)^2)`` in (0, 1]. The episode terminates (failure) when
``|vel| > max_speed`` and times out after ``episode_steps``. Targets are redrawn at every reset.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp


class PointMassState(NamedTuple):
    vel: jax.Array  # [N] m/s
    target: jax.Array  # [N] m/s
    step_count: jax.Array  # [N] int32, steps since reset
    obs: jax.Array  # [N, 3]
    critic_obs: jax.Array  # [N, 4]
    reward: jax.Array  # [N]
    terminated: jax.Array  # [N] bool
    time_out: jax.Array  # [N] bool
    metrics: dict[str, jax.Array]  # each [N]
    key: jax.Array  # [2] uint32, not batched: exercises the "replicate non-batched leaves" rule
    target_range: jax.Array  # [2] m/s (low, high), not batched


@dataclass(kw_only=True, frozen=True)
class PointMassEnv:
    num_envs: int = 64
    episode_steps: int = 40  # time limit, control steps
    accel_gain: float = 0.25  # m/s of velocity change per unit action per step
    max_speed: float = 1.5  # m/s; beyond this the episode terminates
    target_speed: float = 1.0  # m/s; targets are drawn from U(-target_speed, target_speed)
    tracking_sharpness: float = 4.0  # 1/(m/s)^2 in the exponential reward
    obs_size: int = 3
    critic_obs_size: int = 4
    action_size: int = 1

    def _observe(
        self, vel: jax.Array, target: jax.Array, step_count: jax.Array
    ) -> tuple[jax.Array, jax.Array]:
        obs = jnp.stack([vel, target, target - vel], axis=-1)
        progress = step_count.astype(jnp.float32) / self.episode_steps
        return obs, jnp.concatenate([obs, progress[:, None]], axis=-1)

    def reset(self, key: jax.Array) -> PointMassState:
        key, target_key = jax.random.split(key)
        target_range = jnp.array([-self.target_speed, self.target_speed], jnp.float32)
        target = jax.random.uniform(
            target_key, (self.num_envs,), jnp.float32, target_range[0], target_range[1]
        )
        vel = jnp.zeros((self.num_envs,), jnp.float32)
        step_count = jnp.zeros((self.num_envs,), jnp.int32)
        obs, critic_obs = self._observe(vel, target, step_count)
        zeros = jnp.zeros((self.num_envs,), jnp.float32)
        false = jnp.zeros((self.num_envs,), bool)
        return PointMassState(
            vel=vel,
            target=target,
            step_count=step_count,
            obs=obs,
            critic_obs=critic_obs,
            reward=zeros,
            terminated=false,
            time_out=false,
            metrics={"tracking_error_sq": zeros, "action_sq": zeros},
            key=key,
            target_range=target_range,
        )

    def step(self, state: PointMassState, action: jax.Array) -> PointMassState:
        accel = action[:, 0]
        vel = state.vel + self.accel_gain * accel
        error_sq = (vel - state.target) ** 2
        step_count = state.step_count + 1
        terminated = jnp.abs(vel) > self.max_speed
        time_out = (step_count >= self.episode_steps) & ~terminated
        done = terminated | time_out

        key, target_key = jax.random.split(state.key)
        low, high = state.target_range[0], state.target_range[1]
        new_target = jax.random.uniform(target_key, vel.shape, jnp.float32, low, high)
        vel_next = jnp.where(done, 0.0, vel)
        target = jnp.where(done, new_target, state.target)
        step_count = jnp.where(done, 0, step_count)
        obs, critic_obs = self._observe(vel_next, target, step_count)
        return state._replace(
            vel=vel_next,
            target=target,
            step_count=step_count,
            obs=obs,
            critic_obs=critic_obs,
            reward=jnp.exp(-self.tracking_sharpness * error_sq),
            terminated=terminated,
            time_out=time_out,
            metrics={"tracking_error_sq": error_sq, "action_sq": accel**2},
            key=key,
        )
