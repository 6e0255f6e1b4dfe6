"""Answering one pose query: find the image it is about, estimate, time it.

The image comes from one of three places: rendered in the server's PyBullet mirror of the
scene at the pose the request gives (co-simulation: SimTwo's physics, this camera); sent with
the request; or the newest frame of SimTwo's camera stream. Not thread-safe: the server calls
it from one worker thread.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import scenes
from bridge.camera_stream import CameraStream
from bridge.frames import decode_image
from bridge.protocol import Reply, Request, error_reply
from bridge.textproto import ProtocolError
from estimator.inference import PoseEstimator


class PoseService:
    """An estimator and the mirror world it renders requested poses in.

    The mirror renders at the model's input size, as the training images were rendered.
    """

    def __init__(
        self,
        estimator: PoseEstimator,
        scene: scenes.Scene,
        camera: CameraStream | None = None,
        renderer: str = "tiny",
    ) -> None:
        self.estimator = estimator
        self.scene = scene
        self.camera = camera
        width, height = estimator.input_size
        self.world = scenes.World(scene, width=width, height=height, renderer=renderer)

    @classmethod
    def open(
        cls,
        model: str | Path,
        scene: str | Path | None = None,
        camera: CameraStream | None = None,
        renderer: str = "tiny",
        runtime: str = "onnx",
        threads: int | None = None,
    ) -> PoseService:
        """Load `model` and `scene` (default: the bundled scene); warns when the model was
        trained on another scene. runtime and threads: as `PoseEstimator.load`."""
        loaded = scenes.load(scene if scene is not None else scenes.BUNDLED_SCENE)
        estimator = PoseEstimator.load(model, loaded.content_hash, runtime, threads)
        return cls(estimator, loaded, camera, renderer)

    def close(self) -> None:
        """Disconnect the mirror world."""
        self.world.close()

    def answer(self, request: Request, received: float) -> Reply:
        """The reply to `request`, which arrived at `received` (time.monotonic() seconds).

        Bad images and missing camera frames give error replies; other errors propagate.
        """
        try:
            rgb, captured = self._image(request, received)
            estimate = self.estimator.predict(rgb)
        except (ProtocolError, ValueError) as e:
            return error_reply(request.seq, str(e))
        now = time.monotonic()
        return Reply(
            seq=request.seq,
            x=estimate.x,
            y=estimate.y,
            theta=estimate.theta,
            valid=not estimate.ambiguous,
            markers=estimate.markers,
            ms=(now - received) * 1000.0,
            age_ms=(now - captured) * 1000.0,
        )

    def _image(self, request: Request, received: float) -> tuple[np.ndarray, float]:
        """The request's image and when it was taken (time.monotonic() seconds)."""
        if request.pose is not None:
            rgb = self.world.render(request.pose)
            return rgb, time.monotonic()
        if request.image is not None:
            rgb = decode_image(request.image, request.format, request.width, request.height)
            return rgb, received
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
        return frame.rgb(), frame.received
