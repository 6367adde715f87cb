"""The vectorised-environment contract the PPO trainer is written against.

The environment owns batching (``num_envs`` parallel copies) and auto-reset: ``step`` returns, for envs
that finished on this step, the reward, flags and metrics of the finishing transition together with the
*post-reset* observation. The trainer never resets envs itself. ``metrics`` must have the same keys after
``reset`` as after ``step`` (the trainer's per-episode sums are allocated from the reset state).
"""

from __future__ import annotations

from typing import Protocol

import jax


class EnvState(Protocol):
    """Any pytree exposing these batched fields (N = num_envs)."""

    @property
    def obs(self) -> jax.Array:
        """[N, obs_size] float32 policy observation, after any auto-reset."""
        ...

    @property
    def critic_obs(self) -> jax.Array:
        """[N, critic_obs_size] float32 privileged observation for the critic, after any auto-reset."""
        ...

    @property
    def reward(self) -> jax.Array:
        """[N] float32 reward of the transition that produced this state."""
        ...

    @property
    def terminated(self) -> jax.Array:
        """[N] bool, episode ended by failure: the return is not bootstrapped."""
        ...

    @property
    def time_out(self) -> jax.Array:
        """[N] bool, episode hit its time limit: the trainer bootstraps with the value estimate."""
        ...

    @property
    def metrics(self) -> dict[str, jax.Array]:
        """Per-step diagnostic values, each [N] float32; summed per episode by the trainer."""
        ...


class VecEnv(Protocol):
    """Batched, jittable environment. ``reset``/``step`` must be pure and traceable by ``jax.jit``."""

    num_envs: int
    obs_size: int
    critic_obs_size: int
    action_size: int

    def reset(self, key: jax.Array) -> EnvState:
        """Fresh batched state for all ``num_envs`` envs."""
        ...

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """Advance every env one control step with ``action`` [N, action_size]; auto-resets finished envs."""
        ...
