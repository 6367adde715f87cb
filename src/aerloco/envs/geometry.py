"""Ground clearance of collision geoms on a flat floor at z = 0.

The training model lets only the feet collide (MJX has no cylinder-box pairs and every extra pair costs
solver time), so whether a thigh or the trunk touches the ground is read from geometry instead: a geom
touches when its lowest point is below a threshold. This is exact for a flat floor.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

_SPHERE, _CAPSULE, _ELLIPSOID = (
    mujoco.mjtGeom.mjGEOM_SPHERE,
    mujoco.mjtGeom.mjGEOM_CAPSULE,
    mujoco.mjtGeom.mjGEOM_ELLIPSOID,
)
_CYLINDER, _BOX = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_BOX
SUPPORTED = (_SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX)


def lowest_point_z(pos: jax.Array, mat: jax.Array, size: np.ndarray, types: np.ndarray) -> jax.Array:
    """Height of each geom's lowest point.

    Args:
      pos: [G, 3] world positions; mat: [G, 3, 3] world rotations (columns are the geom's axes);
      size: [G, 3] MuJoCo geom sizes; types: [G] mjtGeom values (static).
    Returns: [G] metres above z = 0.
    """
    bad = sorted({int(t) for t in types} - {int(t) for t in SUPPORTED})
    if bad:
        raise ValueError(
            f"geom types {bad} have no clearance formula; supported: {[int(t) for t in SUPPORTED]}"
        )
    up = mat[..., 2, :]  # z-component of each local axis
    axial = jnp.abs(up[..., 2])
    r, half = size[:, 0], size[:, 1]
    extent = {
        int(_SPHERE): jnp.broadcast_to(r, axial.shape),
        int(_CAPSULE): axial * half + r,
        int(_CYLINDER): axial * half + r * jnp.sqrt(jnp.clip(1.0 - axial**2, 0.0, 1.0)),
        int(_BOX): (jnp.abs(up) * size).sum(-1),
        int(_ELLIPSOID): jnp.sqrt(((up * size) ** 2).sum(-1)),
    }
    depth = jnp.zeros_like(axial)
    for t, value in extent.items():
        depth = jnp.where(types == t, value, depth)
    return pos[..., 2] - depth
