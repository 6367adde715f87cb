"""Shape helpers shared by the analysis modules (private)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def as_env_major(x: ArrayLike, event_ndim: int, name: str, dtype: type | None = None) -> np.ndarray:
    """Return ``x`` with a leading env axis.

    Args:
        x: ``[T, *event]`` for one env or ``[E, T, *event]`` for E envs.
        event_ndim: number of trailing per-step axes (0 for a scalar signal, 1 for ``[.., 4]`` feet).
        name: argument name, used in error messages.
        dtype: optional dtype to convert to.

    Returns:
        ``[E, T, *event]`` array (E = 1 when no env axis was given).
    """
    arr = np.asarray(x, dtype=dtype)
    if arr.ndim == event_ndim + 1:
        arr = arr[np.newaxis]
    if arr.ndim != event_ndim + 2:
        raise ValueError(
            f"{name} must have {event_ndim + 1} or {event_ndim + 2} dims ([T, ...] or [E, T, ...]), "
            f"got shape {arr.shape}"
        )
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"{name} has no envs or no time steps (shape {arr.shape})")
    return arr


def surviving_envs(fell: ArrayLike, n_envs: int) -> np.ndarray:
    """Envs whose data feed the locomotion metrics.

    Args:
        fell: bool scalar or ``[E]``: whether each env terminated by falling.
        n_envs: E.

    Returns:
        bool ``[E]``: the envs that did not fall, or every env when all of them fell (so that a speed at
        which the policy always falls still gets numbers, flagged by survival = 0).
    """
    fell_arr = np.asarray(fell, dtype=bool)
    if fell_arr.ndim > 1 or (fell_arr.ndim == 1 and fell_arr.shape[0] != n_envs):
        raise ValueError(f"fell must be a scalar or [{n_envs}], got shape {fell_arr.shape}")
    keep = ~np.broadcast_to(fell_arr, (n_envs,))
    return keep if keep.any() else np.ones(n_envs, dtype=bool)
