"""Where the pose server listens: defaults and the endpoint set (no heavy imports)."""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_HOST = "127.0.0.1"  # loopback unless told otherwise
DEFAULT_UDP_PORT = 9810  # the port SimTwo's shipped scripts talk to (spec §4.4)
DEFAULT_ZMQ_PORT = 5555


@dataclass
class Endpoints:
    """Where the server listens. udp: (host, port), port 0 for any; reply_port: send UDP
    replies to this port of the sender's host instead of its source port; zmq: a ZeroMQ
    endpoint to bind (``tcp://host:port``, port 0 for any); simtwo_camera: SimTwo's camera
    PUB endpoint to subscribe to."""

    udp: tuple[str, int] | None = (DEFAULT_HOST, DEFAULT_UDP_PORT)
    reply_port: int | None = None
    zmq: str | None = None
    simtwo_camera: str | None = None
