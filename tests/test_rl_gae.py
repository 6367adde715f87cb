"""GAE, time-out bootstrap and advantage normalisation on hand-worked numbers."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from aerloco.rl.ppo import bootstrap_time_outs, compute_gae, normalize_advantages

# T=3 steps, N=2 envs; gamma = lam = 0.5 so gamma * lam = 0.25 keeps the arithmetic exact in float32.
REWARDS = jnp.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
VALUES = jnp.array([[1.0, 0.0], [2.0, 1.0], [1.0, 2.0]])
DONES = jnp.array([[False, False], [True, False], [False, False]])  # env 0 ends its episode at t=1
LAST_VALUES = jnp.array([4.0, 4.0])


def test_gae_hand_example_with_done_in_the_middle() -> None:
    returns, advantages = compute_gae(REWARDS, VALUES, DONES, LAST_VALUES, gamma=0.5, lam=0.5)
    # env 0 (done at t=1):
    #   t=2: delta = 5 + 0.5 * 4 (last value) - 1 = 6;            A = 6
    #   t=1: done -> no bootstrap: delta = 3 - 2 = 1;               A = 1 (the t=2 advantage is cut too)
    #   t=0: delta = 1 + 0.5 * V(t=1)=2 -> 1 + 1 - 1 = 1;           A = 1 + 0.25 * 1 = 1.25
    # env 1 (no done):
    #   t=2: delta = 6 + 0.5 * 4 - 2 = 6;                           A = 6
    #   t=1: delta = 4 + 0.5 * 2 - 1 = 4;                           A = 4 + 0.25 * 6 = 5.5
    #   t=0: delta = 2 + 0.5 * 1 - 0 = 2.5;                         A = 2.5 + 0.25 * 5.5 = 3.875
    expected_adv = np.array([[1.25, 3.875], [1.0, 5.5], [6.0, 6.0]])
    np.testing.assert_allclose(advantages, expected_adv, rtol=0, atol=1e-6)
    # returns = A + V
    np.testing.assert_allclose(returns, expected_adv + np.asarray(VALUES), rtol=0, atol=1e-6)


def test_done_at_last_step_ignores_last_value() -> None:
    dones = DONES.at[2, 1].set(True)
    _, adv_a = compute_gae(REWARDS, VALUES, dones, LAST_VALUES, gamma=0.5, lam=0.5)
    _, adv_b = compute_gae(REWARDS, VALUES, dones, jnp.array([4.0, -100.0]), gamma=0.5, lam=0.5)
    np.testing.assert_array_equal(adv_a, adv_b)
    # env 1, t=2 with done: delta = 6 - 2 = 4; t=1: 4 + 0.25 * 4 = 5; t=0: 2.5 + 0.25 * 5 = 3.75
    np.testing.assert_allclose(adv_a[:, 1], [3.75, 5.0, 4.0], atol=1e-6)


def test_time_out_bootstrap() -> None:
    # 1 + 0.99 * 2 = 2.98 where timed out; reward unchanged elsewhere.
    out = bootstrap_time_outs(jnp.array([1.0, 1.0]), jnp.array([2.0, 2.0]), jnp.array([True, False]), 0.99)
    np.testing.assert_allclose(out, [2.98, 1.0], atol=1e-6)


def test_advantage_normalisation_uses_unbiased_std() -> None:
    # mean 2.5; unbiased var = (2.25 + 0.25 + 0.25 + 2.25) / 3 = 5/3, std = 1.290994
    out = normalize_advantages(jnp.array([1.0, 2.0, 3.0, 4.0]))
    np.testing.assert_allclose(out, np.array([-1.5, -0.5, 0.5, 1.5]) / np.sqrt(5 / 3), atol=1e-5)
