"""Collection speed: images per second against the render-bound limit.

Usage: python benchmarks/bench_collect.py [--a-part N]

Measures bare rendering (the World's own getCameraImage call, no detection, no files) at the
default image size on B1 poses, then collects B1 with 1 and 2 workers, and 1/N of dataset A
(every N-th pose, so the whole field is represented) with 2 workers, extrapolating A's time.
The render-bound limit is the bare frames per second times the number of workers.
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import tempfile
import time
from pathlib import Path

import scenes
from estimator.data.collect import collect
from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.freespace import free_space
from estimator.data.sampling import make_spec, poses
from scenes.camera import view_matrix
from scenes.world import pb


def bare_fps(scene: scenes.Scene, jobs) -> float:
    with scenes.World(scene, width=DEFAULT_SIZE[0], height=DEFAULT_SIZE[1]) as world:
        times = []
        for job in jobs[:: max(1, len(jobs) // 300)]:
            world.set_robot_pose(world.camera_robot, scenes.Pose2D(job.x, job.y, job.theta))
            view = view_matrix(world.camera_pose())
            start = time.perf_counter()
            pb.getCameraImage(*DEFAULT_SIZE, viewMatrix=view, **world.image_options)
            times.append(time.perf_counter() - start)
    return 1 / statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a-part", type=int, default=100, help="collect 1/N of dataset A")
    args = parser.parse_args()
    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    b1 = make_spec(space, preset="B1")
    fps = bare_fps(scene, poses(b1, space))
    print(f"{datetime.date.today()}; bare rendering {DEFAULT_SIZE[0]}×{DEFAULT_SIZE[1]} on B1 "
          f"poses: {fps:.1f} frames/s per process")  # fmt: skip
    print()
    print("| dataset | workers | images | seconds | images/s | render-bound limit | ratio | "
          "steady images/s | steady ratio |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    runs = [("B1", b1, 1), ("B1", b1, 2)]
    a_part = make_spec(space, preset="A", shard=(1, args.a_part))
    runs.append((f"A, 1/{args.a_part}", a_part, 2))
    for name, spec, workers in runs:
        with tempfile.TemporaryDirectory() as tmp:
            result = collect(scenes.BUNDLED_SCENE, Path(tmp) / "ds", spec, workers=workers,
                             progress=False)  # fmt: skip
        rate = result.images / result.seconds
        steady = (result.images - 1) / result.steady_seconds
        limit = fps * workers
        print(f"| {name} | {workers} | {result.images} | {result.seconds:.1f} | {rate:.1f} | "
              f"{limit:.1f} | {rate / limit:.2f} | {steady:.1f} | "
              f"{steady / limit:.2f} |")  # fmt: skip
        if name.startswith("A"):
            total = len(poses(make_spec(space, preset="A"), space))
            hours = total / rate / 3600
            note = f"{result.ambiguous} of {result.images} ambiguous in the part"
            print(f"\nDataset A: {total} images; {hours:.1f} h with {workers} workers ({note})")


if __name__ == "__main__":
    main()
