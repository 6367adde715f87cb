"""MLP actor-critic as plain JAX functions over an explicit params pytree.

We write the networks by hand instead of using flax because the params must map 1:1 onto rsl_rl's torch
``nn.Linear`` weights (for the reference test against rsl_rl 5.5.1) and onto ONNX export. The layout is a
contract other modules rely on::

    {
        "actor":  [{"w": [in, out], "b": [out]}, ...],   # hidden layers ELU, last layer linear -> action_size
        "critic": [{"w": [in, out], "b": [out]}, ...],   # same, last layer -> 1
        "std":    [action_size],                         # Gaussian std used directly (rsl_rl "scalar" type)
    }

``w`` is stored as ``[in, out]``, i.e. the transpose of torch's ``nn.Linear.weight`` (``[out, in]``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp

Layer = dict[str, jax.Array]
Params = dict[str, list[Layer] | jax.Array]

# rsl_rl's GaussianDistribution clamps the "scalar" std into [max(std_range[0], 1e-6), std_range[1]] with its
# default std_range = (1e-6, 1e6); we clamp identically so gradients vanish at the same bounds.
STD_MIN = 1e-6
STD_MAX = 1e6

_LOG_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)


def _init_linear(key: jax.Array, fan_in: int, fan_out: int) -> Layer:
    """torch ``nn.Linear`` default init.

    kaiming_uniform(a=sqrt(5)) gives bound = sqrt(2 / (1 + 5)) * sqrt(3 / fan_in) = 1 / sqrt(fan_in), and the
    bias uses the same bound, so both are U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
    """
    bound = 1.0 / math.sqrt(fan_in)
    w_key, b_key = jax.random.split(key)
    return {
        "w": jax.random.uniform(w_key, (fan_in, fan_out), jnp.float32, -bound, bound),
        "b": jax.random.uniform(b_key, (fan_out,), jnp.float32, -bound, bound),
    }


def init_mlp(key: jax.Array, in_size: int, hidden: Sequence[int], out_size: int) -> list[Layer]:
    """Layers ``in_size -> *hidden -> out_size`` with torch-default init."""
    sizes = [in_size, *hidden, out_size]
    keys = jax.random.split(key, len(sizes) - 1)
    return [
        _init_linear(k, fan_in, fan_out)
        for k, fan_in, fan_out in zip(keys, sizes[:-1], sizes[1:], strict=True)
    ]


def init_params(
    key: jax.Array,
    obs_size: int,
    critic_obs_size: int,
    action_size: int,
    actor_hidden: Sequence[int] = (512, 256, 128),
    critic_hidden: Sequence[int] = (512, 256, 128),
    init_std: float = 1.0,
) -> Params:
    """Fresh actor-critic params in the layout described in the module docstring."""
    actor_key, critic_key = jax.random.split(key)
    return {
        "actor": init_mlp(actor_key, obs_size, actor_hidden, action_size),
        "critic": init_mlp(critic_key, critic_obs_size, critic_hidden, 1),
        "std": jnp.full((action_size,), init_std, jnp.float32),
    }


def mlp_apply(layers: Sequence[Layer], x: jax.Array) -> jax.Array:
    """ELU after every layer but the last. ``x``: [..., in] -> [..., out]."""
    for layer in layers[:-1]:
        x = jax.nn.elu(x @ layer["w"] + layer["b"])
    last = layers[-1]
    return x @ last["w"] + last["b"]


def actor_mean(params: Params, obs: jax.Array) -> jax.Array:
    """Action mean. ``obs``: [..., obs_size] (already normalised) -> [..., action_size]."""
    return mlp_apply(params["actor"], obs)


def action_std(params: Params) -> jax.Array:
    """Clamped action std, [action_size]."""
    return jnp.clip(params["std"], STD_MIN, STD_MAX)


def critic_value(params: Params, critic_obs: jax.Array) -> jax.Array:
    """State value. ``critic_obs``: [..., critic_obs_size] (already normalised) -> [...]."""
    return mlp_apply(params["critic"], critic_obs)[..., 0]


def log_prob(mean: jax.Array, std: jax.Array, actions: jax.Array) -> jax.Array:
    """Diagonal Gaussian log density summed over action dims.

    mean/actions [..., A], std [..., A] or [A] -> [...].
    """
    z = (actions - mean) / std
    return jnp.sum(-0.5 * z**2 - jnp.log(std) - _LOG_SQRT_2PI, axis=-1)


def entropy(std: jax.Array, batch_shape: tuple[int, ...] = ()) -> jax.Array:
    """Diagonal Gaussian entropy summed over action dims: std [..., A] -> [...], broadcast to batch_shape."""
    ent = jnp.sum(0.5 + _LOG_SQRT_2PI + jnp.log(std), axis=-1)
    return jnp.broadcast_to(ent, jnp.broadcast_shapes(ent.shape, batch_shape))


def kl_divergence(old_mean: jax.Array, old_std: jax.Array, mean: jax.Array, std: jax.Array) -> jax.Array:
    """KL(old || new) of diagonal Gaussians summed over action dims. [..., A] -> [...]."""
    kl = jnp.log(std / old_std) + (old_std**2 + (old_mean - mean) ** 2) / (2.0 * std**2) - 0.5
    return jnp.sum(kl, axis=-1)
