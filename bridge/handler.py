"""Answering one pose query: find the image it is about, estimate, time it.

The image comes from one of three places: rendered in the server's PyBullet mirror of the
scene at the pose the request gives (co-simulation: SimTwo's physics, this camera); sent with
the request; or the newest frame of SimTwo's camera stream. `valid` and `markers` are decided
as the datasets decide ambiguity, for SimTwo's 640×480 frame of the view: for a render by the
mirror's `AmbiguityJudge`, for an image from the image itself (`estimator.validity`).
`PoseService.answer` runs in the server's worker thread alone (it renders, and PyBullet is
not thread-safe); `PoseService.advance`, from either thread, touches only the clients' pose
filters, which lock (`bridge.pose_filters`).
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np

import scenes
from bridge.camera_stream import CameraStream
from bridge.images import decode_image
from bridge.origin import Origin
from bridge.pose_filters import PoseFilters
from bridge.protocol import Reply, Request, error_reply
from bridge.textproto import ProtocolError
from estimator.data.ambiguity import AmbiguityJudge
from estimator.estimate import Estimator
from estimator.tracking.ekf import noise_for_model, odometry_of


class PoseService:
    """An estimator and the mirror world it renders requested poses in.

    The mirror renders at the model's input size, as the training images were rendered; its
    judge counts the markers SimTwo's 640×480 frame of each render decodes.
    """

    def __init__(
        self,
        estimator: Estimator,
        scene: scenes.Scene,
        camera: CameraStream | None = None,
        renderer: str = "tiny",
    ) -> None:
        self.estimator = estimator
        self.scene = scene
        self.camera = camera
        width, height = estimator.input_size
        self.world = scenes.World(
            scene,
            width=width,
            height=height,
            renderer=renderer,
            attitude=estimator.attitude,
            supersample=estimator.supersample,
        )  # as in the training renders
        self.judge = AmbiguityJudge(self.world, scene)
        noise = noise_for_model(estimator.metrics)
        # None where the camera robot is no differential drive: requests with odometry then
        # get an error reply
        self.filters: PoseFilters | None = None
        if scene.camera is not None:
            with contextlib.suppress(ValueError, KeyError):
                self.filters = PoseFilters(odometry_of(scene.robots[scene.camera.robot]), noise)

    @classmethod
    def open(
        cls,
        model: str | Path,
        scene: str | Path | None = None,
        camera: CameraStream | None = None,
        renderer: str = "tiny",
        runtime: str = "onnx",
        threads: int | None = None,
        fuse_markers: bool = False,
        device: str = "auto",
    ) -> PoseService:
        """Load `model` (a CNN model directory, a baseline directory, or ``analytic``:
        `estimator.markers.baselines.load_estimator`) and `scene` (default: the bundled scene);
        warns when a CNN was trained on another scene. runtime, threads and device: as
        `PoseEstimator.load` (a marker baseline runs on the CPU). fuse_markers: average a
        CNN's pose with the scene's markers' where they agree (`estimator.markers.fusion`)."""
        from estimator.markers.baselines import load_estimator

        loaded = scenes.load(scene if scene is not None else scenes.BUNDLED_SCENE)
        estimator = load_estimator(model, loaded, runtime, threads, device=device)
        if fuse_markers:
            from estimator.markers.fusion import with_markers

            estimator = with_markers(estimator, loaded)
        return cls(estimator, loaded, camera, renderer)

    def close(self) -> None:
        """Disconnect the mirror world."""
        self.world.close()

    def answer(self, request: Request, received: float, client: Origin | None = None) -> Reply:
        """The reply to `request` from `client`, which arrived at `received`
        (time.monotonic() seconds). With odometry, the client's pose filter moves by it and
        takes the estimate; the reply carries the filtered pose.

        Bad images and missing camera frames give error replies; other errors propagate.
        """
        try:
            if request.odometry is not None and self.filters is None:
                raise ProtocolError("odometry given, but the scene's camera robot has no two "
                                    "driven wheels to apply it to")  # fmt: skip
            rgb, captured, markers = self._image(request, received)
            estimate = self.estimator.predict(rgb, markers)
        except (ProtocolError, ValueError) as e:
            self.advance(request, client)
            return error_reply(request.seq, str(e))
        filtered = None
        if request.odometry is not None:
            filtered = self.filters.step(client, request.odometry, estimate.pose,
                                         not estimate.ambiguous)  # fmt: skip
        now = time.monotonic()
        return Reply(
            filtered=filtered,
            seq=request.seq,
            x=estimate.x,
            y=estimate.y,
            theta=estimate.theta,
            valid=not estimate.ambiguous,
            markers=estimate.markers,
            ms=(now - received) * 1000.0,
            age_ms=(now - captured) * 1000.0,
        )

    def advance(self, request: Request, client: Origin | None) -> None:
        """Move `client`'s filter by the odometry of a request that gets no estimate (rejected
        as busy or stale, or failed), so that no wheel motion is lost. Thread-safe."""
        if request.odometry is not None and self.filters is not None:
            self.filters.advance(client, request.odometry)

    def _image(self, request: Request, received: float) -> tuple[np.ndarray, float, int | None]:
        """The request's image, when it was taken (time.monotonic() seconds) and, for a
        render, how many markers SimTwo's frame of it decodes (None: the estimator counts
        them from the image)."""
        if request.pose is not None:
            self.world.set_robot_pose(self.world.camera_robot, request.pose)
            rgb, ids = self.judge.observe()
            return rgb, time.monotonic(), len(ids)
        if request.image is not None:
            rgb = decode_image(request.image, request.format, request.width, request.height)
            return rgb, received, None
        if self.camera is None:
            raise ProtocolError(
                "the request has no pose and this server reads no camera stream "
                "(start it with --simtwo-camera tcp://HOST:9899)"
            )
        frame = self.camera.newest()
        if frame is None:
            raise ProtocolError(
                f"no frame from SimTwo's camera stream {self.camera.endpoint} yet (is the "
                "Cameras window open, with transport ZMQ and Send ticked?)"
            )
        return frame.rgb(), frame.received, None
