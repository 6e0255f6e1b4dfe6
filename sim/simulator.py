"""The Python sim: SimTwo's control loop over PyBullet physics, with the robot camera.

Each script period (the scene's, 40 ms by default) the loop does what SimTwo does (spec
§4.5): update every axis' encoder counts, reset voltage and torque references to 0, call
the controller once, then run the period's 1 ms physics steps. The camera renders the robot's
view each period (or every `decimation` periods) and can be published in SimTwo's camera
format (`CameraPublisher`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import zmq

import scenes
from bridge.images import rgb_to_simtwo_frame
from estimator.tracking.ekf import Odometry, odometry_of
from scenes.camera import SIMTWO_FRAME
from sim.physics import Physics
from sim.simtwo_api import SimTwoAPI

Controller = Callable[[SimTwoAPI], None]


class Sim:
    """One scene under physics. `period` defaults to the scene's script period (s);
    `image_size` (W, H) is the camera's render size, `supersample` its samples per pixel
    along each axis (`scenes.World`)."""

    def __init__(
        self,
        scene: scenes.Scene,
        *,
        period: float | None = None,
        image_size: tuple[int, int] = SIMTWO_FRAME,
        renderer: str = "tiny",
        supersample: int = 1,
    ) -> None:
        self.scene = scene
        self.period = period or scene.environment.script_period
        self.world = scenes.World(scene, width=image_size[0], height=image_size[1],
                                  renderer=renderer, supersample=supersample)  # fmt: skip
        try:
            self.physics = Physics(self.world)
        except Exception:
            self.world.close()
            raise
        self.api = SimTwoAPI(self.physics, self.period)
        self.robot = self.world.camera_robot
        self.steps_per_period = max(1, round(self.period / self.physics.dt))
        self.calls = 0

    def close(self) -> None:
        self.world.close()

    def __enter__(self) -> Sim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def time(self) -> float:
        """Simulated seconds."""
        return self.physics.time

    def step(self, controller: Controller | None = None) -> None:
        """One script period: odometry, references reset, `controller(api)`, physics."""
        self.physics.update_odometry()
        self.physics.reset_references()
        if controller is not None:
            controller(self.api)
        self.calls += 1
        for _ in range(self.steps_per_period):
            self.physics.step()

    def camera(self) -> np.ndarray:
        """The robot camera's image now: RGB uint8 (H, W, 3), row 0 at the top."""
        return self.world.render()

    def pose(self) -> scenes.Pose2D:
        """The camera robot's true pose (GetRobotPos2D)."""
        return self.physics.robot_pose(self.robot)

    def odometry(self) -> Odometry:
        """Wheel radius, track and encoder resolution of the camera robot's axes 0 and 1."""
        return odometry_of(self.scene.robots[self.robot])


class CameraPublisher:
    """A ZeroMQ PUB socket sending frames exactly as SimTwo's Cameras window does (spec
    §3.6): bound at `endpoint` (e.g. ``tcp://127.0.0.1:9899``), send high-water mark 2, one
    single-part message of 640×480 BGRA pixels, bottom row first, per frame."""

    def __init__(self, endpoint: str, context: zmq.Context | None = None) -> None:
        self._socket = (context or zmq.Context.instance()).socket(zmq.PUB)
        self._socket.setsockopt(zmq.SNDHWM, 2)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.bind(endpoint)
        self.endpoint = self._socket.getsockopt(zmq.LAST_ENDPOINT).decode()
        self.sent = 0

    def publish(self, rgb: np.ndarray) -> None:
        """Send one frame (a 640×480 RGB image); dropped, as SimTwo's, when nobody keeps up."""
        if (rgb.shape[1], rgb.shape[0]) != SIMTWO_FRAME:
            w, h = rgb.shape[1], rgb.shape[0]
            raise ValueError(f"SimTwo's camera frames are 640×480, not {w}×{h}")
        try:
            self._socket.send(rgb_to_simtwo_frame(rgb), zmq.DONTWAIT)
            self.sent += 1
        except zmq.Again:
            pass

    def close(self) -> None:
        self._socket.close(linger=0)
