"""`Client`: ask a `simtwo-bridge serve` process for pose estimates over UDP or ZeroMQ."""

from __future__ import annotations

import json
import socket
import time
from urllib.parse import urlsplit

import numpy as np
import zmq

from bridge import protocol, textproto
from bridge.images import FORMATS, encode_image
from bridge.protocol import Reply
from bridge.textproto import ProtocolError
from scenes import Pose2D


class Client:
    """A connection to the bridge at `address`: ``udp://HOST:PORT`` (SimTwo's text convention)
    or ``tcp://HOST:PORT`` (ZeroMQ request/reply).

    `query` sends one request and waits up to `timeout` seconds for its reply, skipping
    replies to earlier requests that come late. Poses are SimTwo's (x, y m; theta rad).
    Not thread-safe: one client per thread.
    """

    def __init__(
        self, address: str, timeout: float = 2.0, local_port: int = 0, *, context=None
    ) -> None:
        url = urlsplit(address)
        if url.scheme not in ("udp", "tcp") or not url.hostname or url.port is None:
            raise ValueError(f"bridge address {address!r}: use udp://HOST:PORT or tcp://HOST:PORT")
        self.address = address
        self.timeout = timeout
        self._seq = 0
        self._udp: socket.socket | None = None
        self._zmq: zmq.Socket | None = None
        if url.scheme == "udp":
            self._server = (url.hostname, url.port)
            self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._udp.bind(("127.0.0.1" if url.hostname == "127.0.0.1" else "", local_port))
            # Connected, the socket takes datagrams from the server alone: no other host can
            # slip in a reply with the next sequence number.
            self._udp.connect(self._server)
        else:
            # DEALER, not REQ: a REQ socket is stuck after a lost reply; a DEALER just moves on.
            self._zmq = (context or zmq.Context.instance()).socket(zmq.DEALER)
            self._zmq.setsockopt(zmq.LINGER, 0)
            self._zmq.connect(address)

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the socket."""
        if self._udp is not None:
            self._udp.close()
        if self._zmq is not None:
            self._zmq.close(linger=0)

    def query(
        self,
        pose: Pose2D | tuple[float, float, float] | None = None,
        image: np.ndarray | None = None,
        format: str = "rgb24",
        quality: int = 90,
        odometry: tuple[int, int] | None = None,
    ) -> Reply:
        """The bridge's estimate: rendered at `pose` in its mirror of the scene, from `image`
        (RGB uint8, sent in `format`, ZeroMQ only), or, with neither, from the newest frame of
        SimTwo's camera stream. `odometry`: the (left, right) encoder counts of the last
        control period; the bridge then keeps a pose filter for this client and the reply's
        `filtered` holds its pose. A reply with `error` set means the bridge could not answer;
        TimeoutError means no reply came."""
        if pose is not None and image is not None:
            raise ValueError("give a pose or an image, not both")
        self._seq += 1
        seq = self._seq
        if self._udp is not None:
            if image is not None:
                raise ValueError("images go over ZeroMQ (tcp://); UDP requests carry a pose")
            self._udp.send(self.udp_request(seq, pose, odometry))
            return self._wait(seq, self._recv_udp)
        header: dict = {"seq": seq}
        if odometry is not None:
            header.update(odo_left=int(odometry[0]), odo_right=int(odometry[1]))
        parts: list[bytes] = []
        if pose is not None:
            x, y, theta = (float(v) for v in _pose_tuple(pose))
            header["pose"] = {"x": x, "y": y, "theta": theta}
        elif image is not None:
            if format not in FORMATS:
                raise ValueError(f"unknown image format {format!r}; use one of {FORMATS}")
            image = np.asarray(image)
            header.update(format=format, width=int(image.shape[1]), height=int(image.shape[0]))
            parts.append(encode_image(image, format, quality))
        self._zmq.send_multipart([b"", json.dumps(header).encode(), *parts])
        return self._wait(seq, self._recv_zmq)

    @staticmethod
    def udp_request(
        seq: int,
        pose: Pose2D | tuple[float, float, float] | None = None,
        odometry: tuple[int, int] | None = None,
    ) -> bytes:
        """The datagram a SimTwo script sends for this query (CR LF, ``%.6g`` numbers)."""
        fields: dict = {"seq": seq}
        if pose is not None:
            x, y, theta = (float(v) for v in _pose_tuple(pose))
            fields.update(x=x, y=y, theta=theta)
        if odometry is not None:
            fields.update(odo_left=int(odometry[0]), odo_right=int(odometry[1]))
        return textproto.encode(fields)

    def _wait(self, seq: int, recv) -> Reply:
        deadline = time.monotonic() + self.timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                reply = recv(left)
            except ProtocolError:
                continue  # a reply garbled on the way answers nothing: wait for the real one
            if reply is not None and reply.seq in (seq, None):
                return reply
        raise TimeoutError(f"no reply from {self.address} within {self.timeout:.1f} s")

    def _recv_udp(self, timeout: float) -> Reply | None:
        self._udp.settimeout(timeout)
        try:
            data = self._udp.recv(65536)
        except (TimeoutError, ConnectionRefusedError):
            return None  # refused: nothing listens there (yet); the deadline decides
        return protocol.decode_udp_reply(data)

    def _recv_zmq(self, timeout: float) -> Reply | None:
        if not self._zmq.poll(int(timeout * 1000) + 1):
            return None
        frames = self._zmq.recv_multipart()
        return protocol.decode_zmq_reply(frames[-1])


def _pose_tuple(pose: Pose2D | tuple[float, float, float]) -> tuple[float, float, float]:
    if isinstance(pose, Pose2D):
        return pose.x, pose.y, pose.theta
    return tuple(pose)
