"""Shared helper of the deploy tests (no tests here): a small untrained policy folder, saved and reloaded."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

HIDDEN = (64, 32)  # small: these tests check plumbing and numerics, not locomotion


def make_policy(folder: Path, normalizer: bool = True, observations=None):
    """An untrained go2-aer/seed policy saved to `folder` and loaded back through `load_policy`;
    `observations` (an `ObservationConfig`) replaces the default policy observation.

    The normaliser gets spread-out mean/var and one zero-variance feature, so the in-graph normalisation
    (including its eps) is exercised rather than the identity.
    """
    import jax
    import jax.numpy as jnp

    from aerloco.envs.observations import critic_size, policy_size
    from aerloco.policy import Policy, load_policy, save_policy
    from aerloco.rl.networks import init_params
    from aerloco.rl.normalizer import NormalizerState
    from aerloco.tasks import make_task

    cfg = make_task("go2-aer", "seed")
    ppo = dataclasses.replace(
        cfg.ppo, actor_hidden=HIDDEN, critic_hidden=(32,), empirical_normalization=normalizer
    )
    cfg = dataclasses.replace(cfg, ppo=ppo)
    if observations is not None:
        cfg = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, observations=observations))
    obs, joints = policy_size(12, cfg.env.observations), 12
    params = init_params(jax.random.PRNGKey(3), obs, critic_size(joints, 4), joints, HIDDEN, (32,))
    obs_norm = None
    if normalizer:
        rng = np.random.default_rng(0)
        var = rng.uniform(0.05, 4.0, obs)
        var[9] = 0.0  # a constant feature (a command entry): denominator = eps
        obs_norm = NormalizerState(
            mean=jnp.asarray(rng.normal(0.0, 0.5, obs), jnp.float32),
            var=jnp.asarray(var, jnp.float32),
            count=jnp.asarray(1e4, jnp.float32),
        )
    save_policy(folder, Policy(cfg, params, obs_norm, folder / "policy.npz", 7))
    return load_policy(folder)
