"""Data-parallel layout: the env batch is split over devices along a 1-D mesh, everything else replicated.

Sharding rule for env-state pytrees (used unless an explicit spec is given): a leaf whose leading
dimension equals ``num_envs`` is sharded along that dimension; every other leaf (scalars, command ranges
``[3, 2]``, a single PRNG key, ...) is replicated. A non-batched leaf that happens to have leading size
``num_envs`` would be sharded too, which is still correct (XLA inserts the communication) but wasteful;
pass an explicit ``env_state_spec`` (a pytree of ``PartitionSpec`` shaped like the env state) for such envs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

ENV_AXIS = "envs"

REPLICATED = PartitionSpec()
ENV_SHARDED = PartitionSpec(ENV_AXIS)


def env_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """1-D mesh over ``devices`` (default: all of ``jax.devices()``) with axis name ``ENV_AXIS``."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.asarray(devices), (ENV_AXIS,))


def leaf_spec(leaf: Any, num_envs: int) -> PartitionSpec:
    """The default rule: shard the leading axis iff it has size ``num_envs``."""
    shape = np.shape(leaf)
    return ENV_SHARDED if len(shape) >= 1 and shape[0] == num_envs else REPLICATED


def batch_specs(tree: Any, num_envs: int) -> Any:
    """Pytree of ``PartitionSpec`` following the default rule."""
    return jax.tree.map(lambda leaf: leaf_spec(leaf, num_envs), tree)


def replicated_specs(tree: Any) -> Any:
    return jax.tree.map(lambda _: REPLICATED, tree)


def check_divisible(num_envs: int, num_devices: int) -> None:
    if num_envs % num_devices != 0:
        raise ValueError(
            f"num_envs={num_envs} must be divisible by the number of devices ({num_devices}) "
            "so that every device holds the same number of envs."
        )


def to_shardings(mesh: Mesh, specs: Any) -> Any:
    """Map a pytree of ``PartitionSpec`` to ``NamedSharding`` on ``mesh``."""
    return jax.tree.map(
        lambda spec: NamedSharding(mesh, spec), specs, is_leaf=lambda x: isinstance(x, PartitionSpec)
    )


def constrain(tree: Any, mesh: Mesh, specs: Any) -> Any:
    """``with_sharding_constraint`` leaf by leaf; for use inside ``jit``."""
    return jax.lax.with_sharding_constraint(tree, to_shardings(mesh, specs))
