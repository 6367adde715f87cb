"""Unit checks of the PPO update rules and config validation."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from aerloco.rl import networks
from aerloco.rl.ppo import (
    PPOConfig,
    adapt_learning_rate,
    clip_grads_per_network,
    init_train_state,
    validate_config,
)
from aerloco.rl.toy_env import PointMassEnv

CFG = PPOConfig()  # desired_kl 0.01, factor 1.5, bounds [1e-5, 1e-2]


@pytest.mark.parametrize(
    ("lr", "kl", "expected"),
    [
        (1e-3, 0.021, 1e-3 / 1.5),  # kl > 2 * 0.01
        (1e-3, 0.02, 1e-3),  # exactly 2x: not strictly above, unchanged
        (1e-3, 0.0049, 1.5e-3),  # 0 < kl < 0.01 / 2
        (1e-3, 0.0, 1e-3),  # kl == 0 (e.g. nothing changed) never raises
        (1e-3, 0.01, 1e-3),  # in band
        (1.2e-5, 0.5, 1e-5),  # lower bound
        (8e-3, 1e-4, 1e-2),  # upper bound
    ],
)
def test_adaptive_lr_rule(lr: float, kl: float, expected: float) -> None:
    out = adapt_learning_rate(jnp.float32(lr), jnp.float32(kl), CFG)
    assert float(out) == pytest.approx(expected, rel=1e-6)


def test_fixed_schedule_keeps_lr() -> None:
    cfg = PPOConfig(schedule="fixed")
    assert float(adapt_learning_rate(jnp.float32(1e-3), jnp.float32(1.0), cfg)) == pytest.approx(1e-3)


def test_bad_schedule_rejected() -> None:
    with pytest.raises(ValueError, match="schedule"):
        PPOConfig(schedule="linear")  # type: ignore[arg-type]


def test_grad_clipping_is_per_network() -> None:
    # actor group (layers + std): norm sqrt(3^2 + 4^2) = 5 > 1 -> scaled by 1 / (5 + 1e-6);
    # critic group: norm sqrt(0.3^2 + 0.4^2) = 0.5 < 1 -> untouched. A single global norm (5.02) would
    # have shrunk the critic too.
    grads = {
        "actor": [{"w": jnp.array([[3.0]]), "b": jnp.array([0.0])}],
        "std": jnp.array([4.0]),
        "critic": [{"w": jnp.array([[0.3]]), "b": jnp.array([0.4])}],
    }
    out = clip_grads_per_network(grads, max_norm=1.0)
    np.testing.assert_allclose(out["actor"][0]["w"], [[0.6]], rtol=1e-5)
    np.testing.assert_allclose(out["std"], [0.8], rtol=1e-5)
    np.testing.assert_allclose(out["critic"][0]["w"], [[0.3]], rtol=1e-7)
    np.testing.assert_allclose(out["critic"][0]["b"], [0.4], rtol=1e-7)


def test_validation_names_the_values() -> None:
    with pytest.raises(ValueError, match=r"num_envs=63 .* \(2\)"):
        validate_config(63, CFG, 2)
    with pytest.raises(ValueError, match=r"batch size 30 .*num_mini_batches=4"):
        validate_config(5, PPOConfig(num_steps_per_env=6), 1)
    with pytest.raises(ValueError, match="num_mini_batches=4"):
        init_train_state(PointMassEnv(num_envs=5), PPOConfig(num_steps_per_env=6), jax.random.PRNGKey(0))


def test_init_matches_torch_linear_bounds() -> None:
    # torch nn.Linear default: weights and bias ~ U(-1/sqrt(fan_in), 1/sqrt(fan_in)); fan_in 64 -> 0.125.
    params = networks.init_params(jax.random.PRNGKey(0), 64, 64, 4, (256,), (256,), init_std=0.7)
    w = np.asarray(params["actor"][0]["w"])
    assert w.shape == (64, 256) and params["critic"][-1]["w"].shape == (256, 1)
    assert np.abs(w).max() <= 0.125 and np.abs(w).max() > 0.124
    # U(-a, a) has std a / sqrt(3) = 0.0722
    assert abs(w.std() - 0.125 / np.sqrt(3)) < 0.002
    np.testing.assert_array_equal(params["std"], np.full(4, 0.7, np.float32))
