"""The robot camera's frames published as SimTwo's Cameras window publishes them, for a bridge
started with ``--simtwo-camera`` (spec §3.6)."""

from __future__ import annotations

import numpy as np
import zmq

from bridge.images import rgb_to_simtwo_frame
from scenes.camera import SIMTWO_FRAME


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
