"""Round-trip latency and saturation throughput of `simtwo-bridge serve`, from a client process.

Usage: python benchmarks/bench_bridge.py --model MODEL_DIR [--threads N ...]
                                         [--runtimes onnx torch] [--requests N] [--seconds S]
                                         [--thread-check]

For each runtime and network thread count, the script starts the server as a subprocess
and, as its client, measures the round trip of sequential requests: a pose to render over
UDP and over ZeroMQ, a 640×480 image over ZeroMQ (rgb24, jpeg). The baseline is the same work
(render + estimate, or estimate) done in this process at the same thread count, timed in
blocks that alternate with the requests'. Last, 4 clients send as fast as they can for
--seconds; the answered requests per second is the throughput at saturation. Prints Markdown tables.
--thread-check instead times PyTorch called from the main thread and from another.
"""

from __future__ import annotations

import argparse
import datetime
import itertools
import platform
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import torch

import scenes
from bridge.client import Client
from bridge.launch import start_server
from estimator.data.freespace import free_space
from estimator.data.sampling import make_spec, poses
from estimator.model.inference import PoseEstimator
from estimator.options import RUNTIMES


def _poses(n: int) -> list[scenes.Pose2D]:
    """n random free poses in the 100 mm square at the field centre (the B sets' region)."""
    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    spec = make_spec(space, region=(-0.05, -0.05, 0.05, 0.05), random=n, seed=1)
    return [scenes.Pose2D(p.x, p.y, p.theta) for p in poses(spec, space)]


def _stats(ms: list[float]) -> tuple[float, float]:
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))


def _timed(fn, items) -> list[float]:
    out = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        out.append((time.perf_counter() - t0) * 1000)
    return out


def _compare(local, remote, items, block: int = 25) -> tuple[list[float], list[float]]:
    """Times of `local(item)` (the baseline) and `remote(item)` over `items`, in alternating
    blocks so that both see the same machine."""
    base, bridge = [], []
    local(items[0])
    remote(items[0])
    for i in range(0, len(items), block):
        base += _timed(local, items[i : i + block])
        bridge += _timed(remote, items[i : i + block])
    return base, bridge


def _checked(reply) -> None:
    if not reply.ok:
        raise RuntimeError(reply.error)


def _saturate(server: tuple[str, int], pose, seconds: float, clients: int = 4):
    """Answered requests per second, and the share rejected as busy or stale, with `clients`
    UDP clients that each send 4 requests per 50 ms read."""
    answered = [0] * clients
    rejected = [0] * clients

    def run(k: int) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(0.05)
            seq, end = 0, time.monotonic() + seconds
            while time.monotonic() < end:
                for _ in range(4):
                    seq += 1
                    sock.sendto(Client.udp_request(seq, pose), server)
                try:
                    while True:
                        data = sock.recvfrom(65536)[0]
                        if b"error" in data:
                            rejected[k] += 1
                        else:
                            answered[k] += 1
                except TimeoutError:
                    pass

    threads = [threading.Thread(target=run, args=(k,)) for k in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    total = sum(answered) + sum(rejected)
    return sum(answered) / seconds, sum(rejected) / max(total, 1)


def _measure(runtime: str, threads: int, model: Path, scene, poses, frames, seconds: float):
    """Rows (request, baseline ms, bridge ms) and the saturation figures at `threads`."""
    torch.set_num_threads(threads)
    estimator = PoseEstimator.load(model, runtime=runtime, threads=threads)
    width, height = estimator.input_size
    with tempfile.TemporaryDirectory() as tmp, scenes.World(scene, width=width,
                                                            height=height) as mirror:  # fmt: skip
        server = start_server(["--model", str(model), "--udp", "127.0.0.1:0", "--zmq",
                               "tcp://127.0.0.1:0", "--threads", str(threads), "--runtime",
                               runtime],
                              Path(tmp) / "server.txt")  # fmt: skip
        try:
            with Client(f"udp://{server.udp[0]}:{server.udp[1]}") as udp, Client(server.zmq) as zq:

                def render(pose):
                    estimator.predict(mirror.render(pose))

                rows = [
                    ("UDP, pose", *_compare(render, lambda p: _checked(udp.query(p)), poses)),
                    ("ZeroMQ, pose", *_compare(render, lambda p: _checked(zq.query(p)), poses)),
                ]
                for fmt in ("rgb24", "jpeg"):
                    send = lambda rgb, f=fmt: _checked(zq.query(image=rgb, format=f))  # noqa: E731
                    rows.append((f"ZeroMQ, 640×480 {fmt}",
                                 *_compare(estimator.predict, send, frames * 4)))  # fmt: skip
            rate, share = _saturate(server.udp, poses[0], seconds)
        finally:
            server.stop()
    return rows, (rate, share, 1000.0 / _stats(rows[0][1])[0])


def _thread_check(model: Path, scene, poses, threads: int) -> list[tuple[str, float]]:
    """PyTorch's estimate alone, p50 ms, called from the main thread and from another one:
    why the server estimates in its main thread."""
    torch.set_num_threads(threads)
    estimator = PoseEstimator.load(model)
    width, height = estimator.input_size
    with scenes.World(scene, width=width, height=height) as world:
        images = [world.render(p) for p in poses[:60]]
    out = [("main thread", _stats(_timed(estimator.predict, images * 2))[0])]
    result = []
    worker = threading.Thread(target=lambda: result.append(_timed(estimator.predict, images * 2)))
    worker.start()
    worker.join()
    out.append(("another thread", _stats(result[0])[0]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--runtimes", nargs="+", default=["onnx", "torch"], choices=RUNTIMES)
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--thread-check", action="store_true",
                    help="only time PyTorch from the main thread and from another")  # fmt: skip
    args = ap.parse_args()
    poses = _poses(args.requests)
    scene = scenes.load(scenes.BUNDLED_SCENE)
    if args.thread_check:
        print("| torch threads | called from | estimate p50 [ms] |\n|--:|---|--:|")
        for threads in args.threads:
            for where, ms in _thread_check(args.model, scene, poses, threads):
                print(f"| {threads} | {where} | {ms:.1f} |")
        return
    with scenes.World(scene) as w:
        frames = [w.render(p) for p in poses[:50]]
    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"model {args.model}, {len(poses)} sequential requests per row\n")  # fmt: skip
    print("| runtime, threads | request | p50 [ms] | p99 [ms] | baseline p50 / p99 [ms] | "
          "bridge adds (p50) [ms] |")  # fmt: skip
    print("|--:|---|--:|--:|--:|--:|")
    saturation = []
    for runtime, threads in itertools.product(args.runtimes, args.threads):
        rows, sat = _measure(runtime, threads, args.model, scene, poses, frames, args.seconds)
        for name, base, bridge in rows:
            (b50, b99), (p50, p99) = _stats(base), _stats(bridge)
            print(f"| {runtime}, {threads} | {name} | {p50:.1f} | {p99:.1f} | {b50:.1f} / "
                  f"{b99:.1f} | {p50 - b50:+.2f} |", flush=True)  # fmt: skip
        saturation.append((f"{runtime}, {threads}", *sat))
    print("\n| runtime, threads | answered at saturation [1/s] | rejected [%] | "
          "baseline 1000 / p50 [1/s] |")  # fmt: skip
    print("|--:|--:|--:|--:|")
    for threads, rate, share, ideal in saturation:
        print(f"| {threads} | {rate:.1f} | {share * 100:.0f} | {ideal:.1f} |")


if __name__ == "__main__":
    main()
