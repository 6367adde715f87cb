"""Velocity commands and the tutorial's command curriculum."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from aerloco.envs.config import CommandConfig, CurriculumConfig


def initial_ranges(cfg: CommandConfig) -> jax.Array:
    """[3, 2] (low, high) of v_x, v_y (m/s) and w_z (rad/s)."""
    return jnp.array([cfg.lin_vel_x_mps, cfg.lin_vel_y_mps, cfg.ang_vel_z_radps], dtype=jnp.float32)


def sample_command(key: jax.Array, ranges: jax.Array, cfg: CommandConfig) -> jax.Array:
    """[3] command (v_x, v_y in m/s, w_z in rad/s).

    Zero with probability `cfg.standing_fraction`; otherwise, with probability
    `cfg.slow_forward_fraction`, (U(slow_forward_min_mps, slow_forward_max_mps), 0, 0); otherwise uniform
    in `ranges` [3, 2].
    """
    k_u, k_s = jax.random.split(key)
    u = jax.random.uniform(k_u, (3,))
    command = ranges[:, 0] + u * (ranges[:, 1] - ranges[:, 0])
    if cfg.slow_forward_fraction > 0.0:  # a Python branch: without it the draws are those of before
        k_f, k_v = jax.random.split(jax.random.fold_in(key, 1))
        lo, hi = cfg.slow_forward_min_mps, cfg.slow_forward_max_mps  # lo = 0 gives the draws of before
        slow = jnp.array([lo + (hi - lo) * jax.random.uniform(k_v), 0.0, 0.0])
        command = jnp.where(jax.random.uniform(k_f) < cfg.slow_forward_fraction, slow, command)
    return jnp.where(jax.random.uniform(k_s) < cfg.standing_fraction, jnp.zeros(3), command)


def widen_ranges(
    ranges: np.ndarray, tracking_per_s: float, weight: float, cfg: CurriculumConfig
) -> np.ndarray:
    """The curriculum step: widen v_x, v_y by `cfg.step_mps` each side if tracking is good, clamped.

    Runs on the host, between training iterations. Args: ranges [3, 2] (NumPy or JAX); tracking_per_s the
    mean episodic linear-tracking reward per second; weight the tracking term's weight. Returns the new
    [3, 2] float32 NumPy ranges (w_z unchanged).
    """
    out = np.array(ranges, dtype=np.float32)
    if not cfg.enabled or tracking_per_s <= cfg.threshold * weight:
        return out
    limits = np.array([cfg.limit_lin_vel_x_mps, cfg.limit_lin_vel_y_mps], dtype=np.float32)
    delta = np.array([-cfg.step_mps, cfg.step_mps], dtype=np.float32)
    out[:2] = np.clip(out[:2] + delta, limits[:, :1], limits[:, 1:])
    return out
