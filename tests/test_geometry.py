"""Lowest points of collision geoms above a flat floor."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aerloco.envs.geometry import lowest_point_z

T = mujoco.mjtGeom


def rot(axis: str, deg: float) -> np.ndarray:
    return Rotation.from_euler(axis, deg, degrees=True).as_matrix()


def test_lowest_points_by_hand():
    size = np.array([[0.1, 0, 0], [0.1, 0.5, 0], [0.1, 0.5, 0], [0.3, 0.2, 0.1]])
    types = np.array([T.mjGEOM_SPHERE, T.mjGEOM_CAPSULE, T.mjGEOM_CYLINDER, T.mjGEOM_BOX])
    mats = np.stack([np.eye(3), rot("x", 60), rot("x", 60), rot("y", 90)])
    pos = np.array([[0, 0, 1.0]] * 4)
    z = np.asarray(lowest_point_z(pos, mats, size, types))
    # sphere 1 - 0.1; capsule axis tilted 60 deg: 1 - 0.5 cos60 - 0.1; cylinder adds the rim r sin60
    # instead of r; box turned 90 deg about y puts its x half-size (0.3) vertical.
    expected = [0.9, 1 - 0.25 - 0.1, 1 - 0.25 - 0.1 * np.sin(np.pi / 3), 0.7]
    np.testing.assert_allclose(z, expected, atol=1e-6)


def test_unsupported_type_is_an_error():
    with pytest.raises(ValueError, match="no clearance formula"):
        lowest_point_z(np.zeros((1, 3)), np.eye(3)[None], np.ones((1, 3)), np.array([T.mjGEOM_MESH]))
