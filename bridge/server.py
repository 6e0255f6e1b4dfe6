"""The pose server: UDP (SimTwo's text convention) and ZeroMQ request/reply in front of one
estimator, with SimTwo's camera stream as an optional image source.

Threads: the caller's thread, the worker, renders and estimates (PyBullet and the network
are used from that thread only); an I/O thread does all socket input and every ZeroMQ send on
the ROUTER socket (a ZeroMQ socket belongs to one thread); a third follows the camera stream.
Requests go through a newest-first `Backlog`; bad ones are answered with an error at once, or
dropped when they are not text. The I/O thread answers the requests it pushes out of the
backlog itself and moves their clients' pose filters by their odometry (the filters lock,
`bridge.pose_filters`). Nothing a client sends or fails to read grows the server's memory.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import zmq

from bridge import protocol
from bridge.backlog import Backlog, Job
from bridge.camera_stream import CameraStream
from bridge.endpoints import Endpoints
from bridge.handler import PoseService
from bridge.images import MAX_SIDE
from bridge.origin import Origin, UdpPeer, ZmqPeer
from bridge.protocol import Reply, error_reply
from bridge.ratelog import RateLimitedLog
from bridge.textproto import ProtocolError, is_text

log = logging.getLogger(__name__)
# bytes: a 4096² BGRA frame and its header fit; a larger message drops the peer
MAX_ZMQ_MESSAGE = MAX_SIDE * MAX_SIDE * 4 + 2**16
ZMQ_HWM = 64  # messages queued per peer each way; a peer that stops reading loses replies
UDP_READ = 65536  # bytes read per datagram, so oversized ones can be told so
# Bytes of datagrams the kernel holds while the I/O thread is busy: at the default 208 KiB
# (256 requests) a burst from several clients is dropped unanswered. Linux caps it at
# net.core.rmem_max.
UDP_RCVBUF = 2**20
_REPLIES = "inproc://simtwo-bridge-replies"


@dataclass
class Counts:
    """What the server did, for its closing line."""

    answered: int = 0
    errors: int = 0
    rejected: int = 0
    dropped: int = 0


class Server:
    """Serve pose queries for `service` on `endpoints` until `stop` is set.

    backlog: requests held while the worker is busy; max_wait_ms: a request that waited
    longer is rejected as stale instead of answered late.
    """

    def __init__(
        self,
        service: PoseService,
        endpoints: Endpoints,
        *,
        backlog: int = 16,
        max_wait_ms: float = 100.0,
        context: zmq.Context | None = None,
    ) -> None:
        self.service = service
        self.endpoints = endpoints
        self.backlog = Backlog(backlog)
        self.max_wait = max_wait_ms / 1000.0
        self.counts = Counts()
        self._bad = RateLimitedLog(log)
        self._context = context or zmq.Context()
        self._own_context = context is None
        self._stop = threading.Event()
        self._udp: socket.socket | None = None
        self._router: zmq.Socket | None = None
        self._replies: zmq.Socket | None = None
        self._io: threading.Thread | None = None
        self._count_lock = threading.Lock()
        self.listening: list[str] = []
        try:
            self._bind()
        except Exception:
            self.close()
            raise

    # --- set-up and tear-down ---------------------------------------------------------

    def _bind(self) -> None:
        ep = self.endpoints
        if ep.udp is not None:
            self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                self._udp.bind(ep.udp)
            except OSError as e:
                raise OSError(f"cannot listen on UDP {ep.udp[0]}:{ep.udp[1]}: {e.strerror}") from e
            self._udp.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RCVBUF)
            got = self._udp.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            if got < UDP_RCVBUF:  # Linux reports twice what it grants
                log.info("UDP receive buffer capped at %d bytes (net.core.rmem_max)", got)
            self._udp.setblocking(False)
            host, port = self._udp.getsockname()
            to = f"port {ep.reply_port} of the sender" if ep.reply_port else "the sender"
            self.listening.append(f"udp {host}:{port} (SimTwo text convention; replies to {to})")
        if ep.zmq is not None:
            self._router = self._context.socket(zmq.ROUTER)
            options = {zmq.LINGER: 0, zmq.SNDHWM: ZMQ_HWM, zmq.RCVHWM: ZMQ_HWM,
                       zmq.MAXMSGSIZE: MAX_ZMQ_MESSAGE}  # fmt: skip
            for option, value in options.items():
                self._router.setsockopt(option, value)
            endpoint = _any_port(ep.zmq)
            try:
                self._router.bind(endpoint)
            except zmq.ZMQError as e:
                raise OSError(f"cannot listen on ZeroMQ {ep.zmq}: {e}") from e
            bound = self._router.getsockopt(zmq.LAST_ENDPOINT).decode()
            self.listening.append(f"zmq {bound} (request/reply: JSON header + image)")
        if self._udp is None and self._router is None:
            raise ValueError("nothing to serve: give --udp or --zmq")
        self._replies = self._context.socket(zmq.PULL)
        self._replies.setsockopt(zmq.LINGER, 0)
        self._replies.bind(_REPLIES + f"-{id(self)}")
        if ep.simtwo_camera is not None:
            self.service.camera = CameraStream(self._context, ep.simtwo_camera)
            self.listening.append(f"camera {ep.simtwo_camera} (SimTwo's ZMQ camera stream)")

    def stop(self) -> None:
        """Ask `serve` to return (safe from signal handlers and other threads)."""
        self._stop.set()

    def close(self) -> None:
        """Stop the I/O and camera threads, close every socket."""
        self._stop.set()
        if self._io is not None:
            self._io.join(timeout=5.0)
        if self.service.camera is not None:
            self.service.camera.close()
        for sock in (self._router, self._replies):
            if sock is not None:
                sock.close(linger=0)
        if self._udp is not None:
            self._udp.close()
        if self._own_context:
            self._context.term()

    # --- the loop -----------------------------------------------------------------------

    def serve(self) -> None:
        """Answer requests until `stop()`. Estimation runs in the calling thread: PyTorch's
        OpenMP threads are 2.8× slower driven from any other (docs/benchmarks.md)."""
        self._io = threading.Thread(target=self._io_loop, name="bridge-io", daemon=True)
        self._io.start()
        try:
            self._work()
        finally:
            self._stop.set()
            self._io.join(timeout=5.0)

    def _io_loop(self) -> None:
        poller = zmq.Poller()
        if self._udp is not None:
            poller.register(self._udp, zmq.POLLIN)
        if self._router is not None:
            poller.register(self._router, zmq.POLLIN)
        poller.register(self._replies, zmq.POLLIN)
        while not self._stop.is_set():
            ready = dict(poller.poll(20))
            if self._udp is not None and self._udp.fileno() in ready:
                self._read_udp()
            if self._router is not None and self._router in ready:
                self._read_zmq()
            if self._replies in ready:
                self._forward_replies()
            deadline = time.monotonic() - self.max_wait
            for job in self.backlog.expire(deadline):
                self._send(job.origin, self._rejection(job, self._stale))

    def _read_udp(self) -> None:
        for _ in range(256):  # then let the other sockets have a turn
            try:
                data, addr = self._udp.recvfrom(UDP_READ)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as e:  # e.g. an ICMP error of an earlier reply, on some systems
                log.debug("UDP receive: %s", e)
                continue
            if not data:
                continue  # SimTwo drops empty datagrams too
            origin = UdpPeer(addr[0], self.endpoints.reply_port or addr[1])
            self._accept(lambda d=data: protocol.parse_udp(d), origin, data)

    def _read_zmq(self) -> None:
        for _ in range(256):
            try:
                frames = self._router.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            # A REQ client puts an empty delimiter after its identity; a DEALER may not.
            n = 2 if len(frames) > 1 and frames[1] == b"" else 1
            origin, parts = ZmqPeer(tuple(frames[:n])), frames[n:]
            self._accept(lambda p=parts: protocol.parse_zmq(p), origin, None)

    def _accept(self, parse, origin: Origin, raw: bytes | None) -> None:
        """Parse one request; queue it, or answer its fault at once."""
        received = time.monotonic()
        try:
            request = parse()
        except ProtocolError as e:
            if raw is not None and not is_text(raw):
                self._count("dropped")
                self._bad(logging.WARNING, "dropped a %d-byte datagram from %s: not text",
                          len(raw), origin)  # fmt: skip
                return
            self._count("errors")
            self._bad(logging.WARNING, "bad request from %s: %s", origin, e)
            self._send(origin, error_reply(e.seq, str(e)))
            return
        for job in self.backlog.put(Job(request, received, origin)):
            busy = f"busy: {self.backlog.capacity} newer requests came first"
            self._send(job.origin, self._rejection(job, busy))

    @property
    def _stale(self) -> str:
        return f"stale: waited more than {self.max_wait * 1000:.0f} ms"

    def _rejection(self, job: Job, why: str) -> Reply:
        """The reply to a request that gets no estimate; its wheel motion still counts."""
        self._count("rejected")
        self.service.advance(job.request, job.origin)
        return error_reply(job.request.seq, why)

    def _forward_replies(self) -> None:
        while True:
            try:
                frames = self._replies.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            self._send_zmq(frames)

    def _send(
        self, origin: Origin, reply: Reply, send_zmq: Callable[[list[bytes]], None] | None = None
    ) -> None:
        """Send `reply` to `origin`: UDP straight from the calling thread (a UDP socket may be
        shared), ZeroMQ through `send_zmq` (default: the ROUTER socket, from the I/O thread)."""
        if isinstance(origin, UdpPeer):
            self._send_udp(origin, reply)
        else:
            (send_zmq or self._send_zmq)([*origin.envelope, protocol.encode_zmq(reply)])

    def _send_udp(self, peer: UdpPeer, reply: Reply) -> None:
        try:
            self._udp.sendto(protocol.encode_udp(reply), (peer.host, peer.port))
        except OSError as e:  # a full send buffer or an unreachable sender: the reply is lost
            log.debug("UDP reply to %s:%d lost: %s", peer.host, peer.port, e)

    def _send_zmq(self, frames: list[bytes]) -> None:
        try:
            self._router.send_multipart(frames, zmq.NOBLOCK)
        except zmq.Again:  # that client stopped reading: its reply is dropped
            self._count("dropped")

    # --- estimation, in the calling thread ---------------------------------------------

    def _work(self) -> None:
        push = self._context.socket(zmq.PUSH)
        push.setsockopt(zmq.LINGER, 0)
        push.connect(_REPLIES + f"-{id(self)}")
        try:
            while not self._stop.is_set():
                job = self.backlog.take(timeout=0.05)
                if job is None:
                    continue
                if time.monotonic() - job.received > self.max_wait:
                    reply = self._rejection(job, self._stale)
                else:
                    reply = self._answer(job)
                # ZeroMQ replies go to the I/O thread, which owns the ROUTER socket
                self._send(job.origin, reply, push.send_multipart)
        finally:
            push.close(linger=0)

    def _answer(self, job: Job) -> Reply:
        try:
            reply = self.service.answer(job.request, job.received, job.origin)
        except Exception:  # a bug or a failing renderer must not stop the server
            log.exception("request %d failed", job.request.seq)
            reply = error_reply(job.request.seq, "internal error; see the server's log")
        self._count("answered" if reply.ok else "errors")
        return reply

    def _count(self, what: str) -> None:
        with self._count_lock:
            setattr(self.counts, what, getattr(self.counts, what) + 1)


def _any_port(endpoint: str) -> str:
    """ZeroMQ spells 'any free port' as ``*``; accept the socket convention ``:0`` too."""
    return endpoint[:-2] + ":*" if endpoint.endswith(":0") else endpoint
