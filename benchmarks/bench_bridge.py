"""Round-trip latency and saturation throughput of `simtwo-bridge serve`, from a client process.

Usage: python benchmarks/bench_bridge.py --model MODEL_DIR [--threads N ...] [--requests N]
                                         [--seconds S]

For each network thread count, the script first times the estimator in this process (the
baseline: render + estimate, and estimate alone on a 640×480 image, at that thread count,
with no server running), then starts the server as a subprocess and, as its client, measures
the round trip of sequential requests: a pose to render over UDP and over ZeroMQ, a 640×480
image over ZeroMQ (rgb24, jpeg). Last, 4 clients send as fast as they can for --seconds; the
answered requests per second is the throughput at saturation. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import datetime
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
from estimator.freespace import free_space
from estimator.inference import PoseEstimator
from estimator.sampling import make_spec, poses


def _poses(n: int) -> list[scenes.Pose2D]:
    """n random free poses in the 100 mm square at the field centre (the B sets' region)."""
    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    spec = make_spec(space, region=(-0.05, -0.05, 0.05, 0.05), random=n, seed=1)
    return [scenes.Pose2D(p.x, p.y, p.theta) for p in poses(spec, space)]


def _stats(ms: list[float]) -> tuple[float, float]:
    return float(np.percentile(ms, 50)), float(np.percentile(ms, 99))


def _baseline(model: Path, poses, frames) -> dict[str, tuple[float, float]]:
    estimator = PoseEstimator.load(model)
    scene = scenes.load(scenes.BUNDLED_SCENE)
    out = {}
    with scenes.World(scene, width=estimator.input_size[0], height=estimator.input_size[1]) as w:
        estimator.predict(w.render(poses[0]))
        times = []
        for p in poses:
            t0 = time.perf_counter()
            estimator.predict(w.render(p))
            times.append((time.perf_counter() - t0) * 1000)
        out["render + estimate"] = _stats(times)
    times = []
    for rgb in frames:
        t0 = time.perf_counter()
        estimator.predict(rgb)
        times.append((time.perf_counter() - t0) * 1000)
    out["estimate 640×480"] = _stats(times)
    return out


def _round_trips(client: Client, items, **kw) -> tuple[float, float]:
    times = []
    for item in items:
        t0 = time.perf_counter()
        reply = client.query(**{kw["key"]: item}, **kw.get("extra", {}))
        times.append((time.perf_counter() - t0) * 1000)
        if not reply.ok:
            raise RuntimeError(reply.error)
    return _stats(times)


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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, required=True)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    poses = _poses(args.requests)
    scene = scenes.load(scenes.BUNDLED_SCENE)
    with scenes.World(scene) as w:
        frames = [w.render(p) for p in poses[:50]]
    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"model {args.model}, {len(poses)} sequential requests per row\n")  # fmt: skip
    print("| network threads | request | p50 [ms] | p99 [ms] | baseline p50 / p99 [ms] | "
          "bridge adds (p50) [ms] |")  # fmt: skip
    print("|--:|---|--:|--:|--:|--:|")
    saturation = []
    for threads in args.threads:
        torch.set_num_threads(threads)
        base = _baseline(args.model, poses, frames)
        with tempfile.TemporaryDirectory() as tmp:
            server = start_server(["--model", str(args.model), "--udp", "127.0.0.1:0", "--zmq",
                                   "tcp://127.0.0.1:0", "--threads", str(threads)],
                                  Path(tmp) / "server.txt")  # fmt: skip
            try:
                udp = f"udp://{server.udp[0]}:{server.udp[1]}"
                rows = []
                with Client(udp) as c:
                    c.query(poses[0])
                    rows.append(("UDP, pose", _round_trips(c, poses, key="pose"),
                                 base["render + estimate"]))  # fmt: skip
                with Client(server.zmq) as c:
                    c.query(poses[0])
                    rows.append(("ZeroMQ, pose", _round_trips(c, poses, key="pose"),
                                 base["render + estimate"]))  # fmt: skip
                    for fmt in ("rgb24", "jpeg"):
                        rows.append((f"ZeroMQ, 640×480 {fmt}",
                                     _round_trips(c, frames * 4, key="image",
                                                  extra={"format": fmt}),
                                     base["estimate 640×480"]))  # fmt: skip
                for name, (p50, p99), (b50, b99) in rows:
                    print(f"| {threads} | {name} | {p50:.1f} | {p99:.1f} | {b50:.1f} / {b99:.1f} "
                          f"| {p50 - b50:+.2f} |", flush=True)  # fmt: skip
                rate, share = _saturate(server.udp, poses[0], args.seconds)
                saturation.append((threads, rate, share, 1000.0 / base["render + estimate"][0]))
            finally:
                server.stop()
    print("\n| network threads | answered at saturation [1/s] | rejected [%] | "
          "baseline 1000 / p50 [1/s] |")  # fmt: skip
    print("|--:|--:|--:|--:|")
    for threads, rate, share, ideal in saturation:
        print(f"| {threads} | {rate:.1f} | {share * 100:.0f} | {ideal:.1f} |")


if __name__ == "__main__":
    main()
