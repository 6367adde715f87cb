"""Robot specs built from MuJoCo Menagerie through MjSpec; one small file per robot."""

from aerloco.robots.anymal_c import ANYMAL_C
from aerloco.robots.go1 import GO1
from aerloco.robots.go2 import GO2
from aerloco.robots.spec import PhysicsConfig, RobotModel, RobotModelError, RobotSpec, build_model

ROBOTS: dict[str, RobotSpec] = {"go2": GO2, "go1": GO1, "anymal-c": ANYMAL_C}

__all__ = [
    "GO1",
    "GO2",
    "ROBOTS",
    "PhysicsConfig",
    "RobotModel",
    "RobotModelError",
    "RobotSpec",
    "build_model",
]
