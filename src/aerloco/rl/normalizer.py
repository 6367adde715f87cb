"""Running empirical observation normaliser with rsl_rl 5.5.1 ``EmpiricalNormalization`` semantics.

rsl_rl keeps a running mean/variance over every sample seen (not per env), merges each new batch with the
parallel-variance formula, and normalises as ``(x - mean) / (sqrt(var) + eps)`` with ``eps = 1e-2`` added
to the *std* (not the variance). Its optional ``until`` cut-off is unused by rsl_rl's MLP models; omitted.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

# rsl_rl's EmpiricalNormalization default: added to the std, bounds the gain on constant features at 100x.
NORMALIZER_EPS = 1e-2


class NormalizerState(NamedTuple):
    """Running statistics; a pytree.

    ``count`` is float32 rather than rsl_rl's int64 because JAX defaults to 32-bit and an int32 sample count
    would overflow after ~2e9 samples (~20k iterations at 4096 envs x 24 steps); the float rounding only
    perturbs the merge rate by ~1e-7 relative.
    """

    mean: jax.Array  # [D]
    var: jax.Array  # [D], population variance
    count: jax.Array  # [], samples seen


def normalizer_init(size: int) -> NormalizerState:
    """Identity-ish start (mean 0, var 1), as rsl_rl; the first update overwrites both entirely."""
    return NormalizerState(
        mean=jnp.zeros((size,), jnp.float32),
        var=jnp.ones((size,), jnp.float32),
        count=jnp.zeros((), jnp.float32),
    )


def normalizer_update(state: NormalizerState, x: jax.Array) -> NormalizerState:
    """Merge a batch ``x`` [N, D] into the running statistics (rsl_rl's update formula, exactly)."""
    batch_count = jnp.asarray(x.shape[0], state.count.dtype)
    batch_mean = jnp.mean(x, axis=0)
    batch_var = jnp.var(x, axis=0)
    count = state.count + batch_count
    rate = batch_count / count
    delta = batch_mean - state.mean
    mean = state.mean + rate * delta
    var = state.var + rate * (batch_var - state.var + delta * (batch_mean - mean))
    return NormalizerState(mean=mean, var=var, count=count)


def normalize(state: NormalizerState, x: jax.Array) -> jax.Array:
    """``x`` [..., D] -> [..., D]."""
    return (x - state.mean) / (jnp.sqrt(state.var) + NORMALIZER_EPS)
