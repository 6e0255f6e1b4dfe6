"""Ways to flag ambiguous images (no marker decodable in SimTwo's 640×480 frame), compared.

Usage: python benchmarks/bench_ambiguity.py [--poses N] [--seed S]

For N random poses over the whole field and over the B square, each method's flags are
compared with the reference — OpenCV on the full 640×480 render — and timed per image
(the stored 224×168 image is rendered and decoded in every case, and not counted).
"""

from __future__ import annotations

import argparse
import datetime
import math
import time

import cv2
import numpy as np

import scenes
from estimator.data.ambiguity import AmbiguityJudge
from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.freespace import free_space
from estimator.data.sampling import B_SQUARE
from scenes.markers import decoded_ids


def _poses(space, region, n: int, rng: np.random.Generator) -> list[scenes.Pose2D]:
    out: list[scenes.Pose2D] = []
    while len(out) < n:
        x, y = rng.uniform(region[0], region[2]), rng.uniform(region[1], region[3])
        if space.free([[x, y]])[0]:
            out.append(scenes.Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
    return out


def _timed(fn, *args):
    start = time.perf_counter()
    result = fn(*args)
    return result, time.perf_counter() - start


def _flag_by_render(world, camera, model, detector) -> bool:
    image = world.render_from(camera, model)
    return not decoded_ids(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), detector)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    detector = scenes.aruco_detector()
    world = scenes.World(scene, width=DEFAULT_SIZE[0], height=DEFAULT_SIZE[1])
    judge = AmbiguityJudge(world, scene)
    full = world.camera.resized(640, 480)
    half = world.camera.resized(320, 240)
    rng = np.random.default_rng(args.seed)
    print(f"{datetime.date.today()}, {args.poses} poses per region, stored size {DEFAULT_SIZE}")
    print()
    print("| region | method | agrees with 640×480 | ms per image | ambiguous |")
    print("|---|---|---|---|---|")
    for name, region in (("whole field", space.bounds), ("B square", B_SQUARE)):
        methods = {k: {"agree": 0, "seconds": 0.0, "flagged": 0} for k in
                   ("640×480 render (reference)", "stored image only", "320×240 render",
                    "judge (stored, geometry, patches)")}  # fmt: skip
        for pose in _poses(space, region, args.poses, rng):
            world.set_robot_pose(world.camera_robot, pose)
            camera = world.camera_pose()
            stored, bodies = world.render_with_bodies(camera)
            ids = decoded_ids(cv2.cvtColor(stored, cv2.COLOR_RGB2GRAY), detector)
            reference, t_ref = _timed(_flag_by_render, world, camera, full, detector)
            results = {
                "640×480 render (reference)": (reference, t_ref),
                "stored image only": _timed(lambda found: not found, ids),
                "320×240 render": _timed(_flag_by_render, world, camera, half, detector),
                "judge (stored, geometry, patches)": _timed(
                    lambda c, found, b: judge.decide(c, found, b)[0], camera, ids, bodies
                ),
            }
            for key, (flag, seconds) in results.items():
                m = methods[key]
                m["agree"] += flag == reference
                m["seconds"] += seconds
                m["flagged"] += flag
        for key, m in methods.items():
            print(f"| {name} | {key} | {100 * m['agree'] / args.poses:.1f} % | "
                  f"{1000 * m['seconds'] / args.poses:.2f} | "
                  f"{100 * m['flagged'] / args.poses:.1f} % |")  # fmt: skip
    world.close()


if __name__ == "__main__":
    main()
