"""Where a request came from, and so where its reply goes (no heavy imports)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class UdpPeer:
    """A UDP client: the host and port its replies go to (the sender's, or the server's
    reply port on the sender's host)."""

    host: str
    port: int

    def __str__(self) -> str:
        return f"udp {self.host}:{self.port}"


@dataclass(frozen=True)
class ZmqPeer:
    """A ZeroMQ client: the ROUTER socket's envelope its replies go back with (its identity,
    and the empty delimiter a REQ socket adds)."""

    envelope: tuple[bytes, ...]

    def __str__(self) -> str:
        return f"zmq peer {self.envelope[0].hex()[:10]}"


# A client of the server; hashable, so it also keys the client's pose filter.
Origin = UdpPeer | ZmqPeer
