"""SimTwo's camera stream: subscribe to its ZeroMQ PUB socket and keep the newest frame.

SimTwo binds ``tcp://*:9899`` when its Cameras window opens (transport "ZMQ", spec §3.6) and
sends every captured frame as one message of 640×480 BGRA pixels, bottom row first, with a
send high-water mark of 2. Only the newest frame matters to a pose query, so the subscriber
conflates: older frames are dropped in ZeroMQ, memory stays at one frame.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass

import numpy as np
import zmq

from bridge.images import simtwo_frame_to_rgb
from bridge.ratelog import RateLimitedLog
from scenes.camera import SIMTWO_FRAME

log = logging.getLogger(__name__)
FRAME_BYTES = SIMTWO_FRAME[0] * SIMTWO_FRAME[1] * 4
MAX_MESSAGE = 64 * FRAME_BYTES  # larger messages drop the connection (ZeroMQ reconnects)


@dataclass(frozen=True)
class Frame:
    """One camera frame: its bytes as SimTwo sent them, when it arrived (time.monotonic()
    seconds) and its number since the subscription started (1, 2, …)."""

    data: bytes
    received: float
    number: int

    def rgb(self) -> np.ndarray:
        """The frame upright, as RGB (480, 640, 3)."""
        return simtwo_frame_to_rgb(self.data, *SIMTWO_FRAME)


class CameraStream:
    """A thread subscribed to `endpoint` (e.g. ``tcp://127.0.0.1:9899``) holding the newest
    640×480 frame; frames of another size are refused with a logged error."""

    def __init__(self, context: zmq.Context, endpoint: str) -> None:
        self.endpoint = endpoint
        self._socket = context.socket(zmq.SUB)
        self._socket.setsockopt(zmq.CONFLATE, 1)
        self._socket.setsockopt(zmq.MAXMSGSIZE, MAX_MESSAGE)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.setsockopt(zmq.SUBSCRIBE, b"")
        self._socket.connect(endpoint)
        self._lock = threading.Lock()
        self._newest: Frame | None = None
        self._count = 0
        self.rejected = 0
        self._stop = threading.Event()
        self._bad = RateLimitedLog(log, per_second=1)
        self._thread = threading.Thread(target=self._run, name="simtwo-camera", daemon=True)
        self._thread.start()

    def newest(self) -> Frame | None:
        """The newest good frame, or None before the first one."""
        with self._lock:
            return self._newest

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        self._thread.join(timeout=2.0)

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                if not self._socket.poll(100):
                    continue
                data = self._socket.recv(copy=True)
                now = time.monotonic()
                if len(data) != FRAME_BYTES:
                    self.rejected += 1
                    self._bad(
                        logging.ERROR,
                        "camera stream %s: a message of %d bytes is not a SimTwo frame "
                        "(640×480 BGRA = %d bytes); ignored",
                        self.endpoint, len(data), FRAME_BYTES,
                    )  # fmt: skip
                    continue
                with self._lock:
                    self._count += 1
                    self._newest = Frame(data, now, self._count)
        finally:
            self._socket.close(linger=0)
