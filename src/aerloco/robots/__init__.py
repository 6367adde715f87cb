"""Robot specs built from MuJoCo Menagerie through MjSpec; one small file per robot."""

from aerloco.robots.go2 import GO2
from aerloco.robots.spec import PhysicsConfig, RobotModel, RobotModelError, RobotSpec, build_model

ROBOTS: dict[str, RobotSpec] = {"go2": GO2}

__all__ = ["GO2", "ROBOTS", "PhysicsConfig", "RobotModel", "RobotModelError", "RobotSpec", "build_model"]
