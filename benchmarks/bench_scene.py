"""Scene load, world build and render times, against bare PyBullet getCameraImage.

Usage: python benchmarks/bench_scene.py [SCENE ...] [--repeats N] [--renderer tiny|egl]

For each scene: load time (with and without the marker search), world build time, and per
frame at 640×480, 320×240 and 224×224 the time of World.render(pose) beside a bare
getCameraImage of the same view in the same client (no robot placement, no background
painting). Prints a Markdown table for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import scenes
from scenes.camera import view_matrix
from scenes.world import pb

SIZES = [(640, 480), (320, 240), (224, 224)]


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up: first renders load textures into the rasteriser
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1000


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def bench(folder: Path, repeats: int, renderer: str) -> list[str]:
    rows = []
    load_ms = _median_ms(lambda: scenes.load(folder), repeats)
    bare_load_ms = _median_ms(lambda: scenes.load(folder, markers=False), repeats)
    scene = scenes.load(folder)
    rows.append(f"| {folder.name} | load | {load_ms:.1f} ms ({bare_load_ms:.1f} ms without the "
                f"marker search, {len(scene.markers)} markers) | | |")  # fmt: skip
    rng = np.random.default_rng(0)
    poses = [
        scenes.Pose2D(float(rng.uniform(-0.7, 0.7)), float(rng.uniform(-0.45, 0.45)),
                      float(rng.uniform(-math.pi, math.pi)))
        for _ in range(repeats)
    ]  # fmt: skip
    for width, height in SIZES:
        start = time.perf_counter()
        world = scenes.World(scene, width=width, height=height, renderer=renderer)
        build_ms = (time.perf_counter() - start) * 1000
        with world:
            it = iter(poses * 2)
            render_ms = _median_ms(lambda w=world, i=it: w.render(next(i)), repeats)
            # The bare call: exactly the getCameraImage that render() makes, for the view of
            # each pose, without placing the robot or painting floor and sky.
            bare_times = []
            for pose in poses:
                world.set_robot_pose(world.camera_robot, pose)
                view = view_matrix(world.camera_pose())
                bare_times.append(
                    _median_ms(
                        lambda w=world, v=view, wh=(width, height): pb.getCameraImage(
                            wh[0], wh[1], viewMatrix=v, **w.image_options
                        ),
                        1,
                    )
                )
            bare_ms = statistics.median(bare_times)
        rows.append(
            f"| {folder.name} | render {width}×{height} | {render_ms:.1f} ms | {bare_ms:.1f} ms "
            f"| {render_ms / bare_ms:.2f} (build {build_ms:.0f} ms) |"
        )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", type=Path, default=[scenes.BUNDLED_SCENE])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    args = parser.parse_args()
    print(
        f"{datetime.date.today()}, {_cpu()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, PyBullet API {pb.getAPIVersion()}, {args.renderer}"
    )
    print()
    print("| scene | what | simtwo-bridge | bare getCameraImage | ratio |")
    print("|---|---|---|---|---|")
    for folder in args.scenes:
        for row in bench(folder, args.repeats, args.renderer):
            print(row)


if __name__ == "__main__":
    main()
