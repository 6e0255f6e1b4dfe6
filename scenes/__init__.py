"""SimTwo scenes: XML → scene model → PyBullet world → robot camera images. Imports no other
package of this project."""

from scenes.camera import CameraModel
from scenes.errors import SceneError, SceneWarning
from scenes.expressions import Defines, ExpressionError, evaluate
from scenes.loader import BUNDLED_SCENE, load, load_string
from scenes.markers import aruco_detector
from scenes.model import (
    CameraMount,
    Environment,
    Joint,
    Marker,
    Obstacle,
    Pose2D,
    Pose3D,
    Robot,
    Scene,
    Sensor,
    Shell,
    Solid,
)
from scenes.placement import poses_at, set_robot_pos, start_pose


def __getattr__(name: str):
    # PyBullet is imported only by code that builds a world, not by the loader.
    if name == "World":
        from scenes.world import World

        return World
    raise AttributeError(f"module 'scenes' has no attribute {name!r}")


__all__ = [
    "BUNDLED_SCENE",
    "CameraModel",
    "CameraMount",
    "Defines",
    "Environment",
    "ExpressionError",
    "Joint",
    "Marker",
    "Obstacle",
    "Pose2D",
    "Pose3D",
    "Robot",
    "Scene",
    "SceneError",
    "SceneWarning",
    "Sensor",
    "Shell",
    "Solid",
    "World",
    "aruco_detector",
    "evaluate",
    "load",
    "load_string",
    "poses_at",
    "set_robot_pos",
    "start_pose",
]
