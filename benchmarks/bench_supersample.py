"""What supersampling costs: render time per image with 1, 2, … K × K samples per pixel.

Usage: python benchmarks/bench_supersample.py [SCENE] [--size W H] [--max K] [--poses N]

Renders the same N random poses (robot at rest) with each number of samples per pixel and
prints a Markdown table of the median time per image, its ratio to one sample, and the
share of SimTwo's 40 ms control period it takes.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import statistics
import time

import numpy as np

import scenes
from estimator.data.dataset import DEFAULT_SIZE

CONTROL_PERIOD_MS = 40.0


def _times_ms(world: scenes.World, poses: list[scenes.Pose2D]) -> list[float]:
    world.render(poses[0])  # warm-up: the first render loads the textures
    out = []
    for pose in poses:
        start = time.perf_counter()
        world.render(pose)
        out.append((time.perf_counter() - start) * 1000)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", nargs="?", default=scenes.BUNDLED_SCENE)
    parser.add_argument("--size", nargs=2, type=int, default=DEFAULT_SIZE, metavar=("W", "H"))
    parser.add_argument("--max", type=int, default=3, help="largest K (default 3)")
    parser.add_argument("--poses", type=int, default=100)
    args = parser.parse_args()
    scene = scenes.load(args.scene)
    rng = np.random.default_rng(0)
    poses = [
        scenes.Pose2D(float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.45, 0.45)),
                      float(rng.uniform(-math.pi, math.pi)))
        for _ in range(args.poses)
    ]  # fmt: skip
    w, h = args.size
    print(f"{datetime.date.today()}, {os.cpu_count()} cores, {w}×{h}, {args.poses} poses, "
          "TinyRenderer, robot at rest\n")  # fmt: skip
    print("| samples per pixel | render size | median [ms] | p95 [ms] | ratio to 1 | of 40 ms |")
    print("|---|---|--:|--:|--:|--:|")
    base = None
    for k in range(1, args.max + 1):
        with scenes.World(scene, width=w, height=h, attitude="rest", supersample=k) as world:
            times = _times_ms(world, poses)
        median = statistics.median(times)
        p95 = float(np.percentile(times, 95))
        base = base or median
        print(f"| {k}×{k} | {w * k}×{h * k} | {median:.1f} | {p95:.1f} | {median / base:.2f} "
              f"| {median / CONTROL_PERIOD_MS:.0%} |")  # fmt: skip


if __name__ == "__main__":
    main()
