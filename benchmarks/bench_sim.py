"""The Python sim: real-time factor with and without the camera, and localization errors
along the bundled scene's routes.

Usage: python benchmarks/bench_sim.py [--model MODEL_DIR] [--seconds S] [--starts N]
                                      [--noise-scale K] [--slip V] [--relocalize N]
                                      [--routes FILE ...] [--fuse-markers]

Real-time factor: simulated seconds per wall-clock second of the AGV driving at constant
voltages (physics and control loop only), then rendering the camera every control period at
224×168 and at SimTwo's 640×480, then estimating the pose from each frame (render +
onnxruntime). Routes: each file in the scene's routes/ driven with the model (default: the
shipped one) through the pose filter; position and heading errors of odometry alone, the raw
valid estimates and the filter against the true pose (--routes: other route files, such as
benchmarks/routes/, which no setting was chosen on). --attitude: along the tour, the sim
camera's attitude, and the raw estimates from it against renders at the same 2-D poses with
the robot as placed and at rest. --starts N drives each route N times, from its start and from
N − 1 starts moved by up to 2 cm and 3° (seeded): the follower's path, and so every image,
changes with the estimates, and one run cannot tell models a millimetre apart. --noise-scale K
multiplies the filter's estimate noise (both σ's of `noise_for_model`, its factor included)
by K, to measure how much the filter should trust the model; the correlation of the raw
estimates' errors from one period to the next says why it should trust them less than their
test errors alone say. --slip V makes the encoders the filter reads slip as a real robot's do
(`sim.closed_loop.SlippingEncoders`: variance V m² per metre rolled, per wheel; 1e-4 is
`FilterNoise.slip`), seeded per start: the sim's own odometry is almost exact. --relocalize N
sets how many gated-out estimates in a row that agree relocalize the filter (0: never).
--fuse-markers: the estimates are the model's fused with the analytic marker method
(`estimator.markers.fusion`, as sim --fuse-markers gives them); the filter's noise is still the
model's, times --noise-scale. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import datetime
import math
import platform
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

import scenes
from estimator.markers.fusion import with_markers
from estimator.model.inference import BUNDLED_MODEL, PoseEstimator
from estimator.tracking.ekf import FilterNoise, noise_for_model
from scenes.transforms import rotation
from sim.closed_loop import SlippingEncoders, drive_route, errors, local_source
from sim.report import error_cells
from sim.route import ROUTES, load_route
from sim.simulator import Sim

START_SHIFT_M = 0.02  # --starts: largest move of a start, per axis
START_TURN_RAD = math.radians(3.0)
LAGS = (1, 5, 25)  # control periods between the estimates whose errors are correlated


def _rtf(scene, size, seconds: float, per_period=None, supersample: int = 1) -> float:
    with Sim(scene, image_size=size, supersample=supersample) as sim:

        def control(api) -> None:
            api.SetAxisVoltageRef(sim.robot, 0, 2.0)
            api.SetAxisVoltageRef(sim.robot, 1, 2.2)

        t0 = time.perf_counter()
        for _ in range(round(seconds / sim.period)):
            sim.step(control)
            if per_period is not None:
                per_period(sim)
        return sim.time / (time.perf_counter() - t0)


def _attitude(scene, estimator, noise) -> None:
    """Along the tour: the sim camera's attitude against the robot's placed and resting ones,
    and the raw estimates from the sim's camera against those from renders at the same 2-D
    pose with the robot as placed and at rest (`scenes.World`'s attitudes)."""
    route = load_route(scene.folder / ROUTES / "tour.toml")
    w, h = estimator.input_size
    rows = []
    placed = scenes.World(scene, width=w, height=h, attitude="placed")
    rest = scenes.World(scene, width=w, height=h, attitude="rest")
    try:
        with Sim(scene, image_size=(w, h)) as sim:

            def source(sim: Sim):
                pose = sim.pose()
                images = (sim.camera(), rest.render(pose), placed.render(pose))
                rows.append((pose, sim.world.camera_pose(), *map(estimator.predict, images)))
                return rows[-1][2]

            drive_route(sim, route, source, seconds=300, noise=noise)
        nominal = {
            name: world.camera_pose() for name, world in (("placed", placed), ("rest", rest))
        }
    finally:
        placed.close()
        rest.close()

    def elevation(cam) -> float:
        return math.degrees(math.asin(rotation(cam)[2, 2]))  # the optical axis is the camera's +z

    up = np.array([elevation(c) for _, c, *_ in rows])
    z = np.array([c.position[2] for _, c, *_ in rows])
    print(f"\nCamera along the tour ({len(rows)} periods): optical axis elevation "
          f"{up.mean():.2f}° (σ {up.std():.2f}°; placed {elevation(nominal['placed']):.2f}°, at "
          f"rest {elevation(nominal['rest']):.2f}°), height {z.mean() * 1e3:.1f} mm (placed "
          f"{nominal['placed'].position[2] * 1e3:.1f}, at rest "
          f"{nominal['rest'].position[2] * 1e3:.1f} mm)\n")  # fmt: skip
    print(f"Model: trained on renders with the robot {estimator.attitude}.\n")
    print("| image | valid estimates | position error mean / p95 [mm] | heading error mean [°] |")
    print("|---|--:|--:|--:|")
    labels = ("the sim's camera", "render, robot at rest", "render, robot as placed")
    for i, label in enumerate(labels, 2):
        ok = [(r[0], r[i]) for r in rows if not r[i].ambiguous]
        pos = np.array([math.hypot(e.x - p.x, e.y - p.y) for p, e in ok]) * 1e3
        head = [abs(math.degrees(math.remainder(e.theta - p.theta, math.tau))) for p, e in ok]
        print(f"| {label} | {len(ok)} | {pos.mean():.1f} / {np.percentile(pos, 95):.1f} | "
              f"{np.mean(head):.2f} |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=BUNDLED_MODEL)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated s per RTF row")
    ap.add_argument("--attitude", action="store_true",
                    help="only: the sim camera against a level render on the tour")  # fmt: skip
    ap.add_argument("--starts", type=int, default=1,
                    help="runs per route; after the first, from moved starts")  # fmt: skip
    ap.add_argument("--noise-scale", type=float, default=1.0,
                    help="factor on the filter's estimate noise (default 1)")  # fmt: skip
    ap.add_argument("--slip", type=float, default=0.0,
                    help="odometry slip, m²/m per wheel (default 0: the sim's)")  # fmt: skip
    ap.add_argument("--relocalize", type=int, default=FilterNoise().relocalize,
                    help="outliers in a row that relocalize the filter (0: never)")  # fmt: skip
    ap.add_argument("--routes", type=Path, nargs="+", default=None,
                    help="route files to drive (default: the scene's routes/)")  # fmt: skip
    ap.add_argument("--fuse-markers", action="store_true",
                    help="estimates fused with the analytic marker method")  # fmt: skip
    args = ap.parse_args()
    if args.starts < 1:
        ap.error(f"--starts {args.starts}: expected at least 1")
    if not args.noise_scale > 0:
        ap.error(f"--noise-scale {args.noise_scale}: expected a factor > 0")
    if args.slip < 0:
        ap.error(f"--slip {args.slip}: expected a variance per metre >= 0")
    if args.relocalize < 0:
        ap.error(f"--relocalize {args.relocalize}: expected a count >= 0 (0: never)")
    scene = scenes.load(scenes.BUNDLED_SCENE)
    estimator = PoseEstimator.load(args.model, scene.content_hash, runtime="onnx")
    if args.fuse_markers:
        estimator = with_markers(estimator, scene)
    size = estimator.input_size
    if args.attitude:
        print(f"{datetime.date.today()}, {platform.machine()}, model {args.model}")
        _attitude(scene, estimator, noise_for_model(estimator.metrics))
        return
    print(f"{datetime.date.today()}, {platform.machine()}, model {args.model}"
          f"{' fused with the markers' * args.fuse_markers}, estimate noise "
          f"×{args.noise_scale:g}, odometry slip {args.slip:g} m²/m, "
          f"relocalize after {args.relocalize or 'never'}\n")  # fmt: skip
    print("| loop | real-time factor |\n|---|--:|")
    rows = [
        ("physics + control (1 ms steps, 40 ms periods)", _rtf(scene, size, args.seconds)),
        (f"+ camera {size[0]}×{size[1]} every period",
         _rtf(scene, size, args.seconds, lambda s: s.camera())),
        ("+ camera 640×480 every period", _rtf(scene, (640, 480), args.seconds,
                                              lambda s: s.camera())),
        (f"+ camera {size[0]}×{size[1]} and the estimate every period",
         _rtf(scene, size, args.seconds, lambda s: estimator.predict(s.camera()),
              estimator.supersample)),
    ]  # fmt: skip
    for name, rtf in rows:
        print(f"| {name} | {rtf:.2f} |")
    print("\n| route | reached | pose from | position error mean / p95 / max [mm] | "
          "heading error mean / p95 / max [°] |\n|---|--:|---|--:|--:|")  # fmt: skip
    noise = noise_for_model(estimator.metrics)
    noise = replace(noise, estimate_xy=noise.estimate_xy * args.noise_scale,
                    estimate_theta=noise.estimate_theta * args.noise_scale,
                    relocalize=args.relocalize)  # fmt: skip
    spread = []
    for path in args.routes or sorted((scene.folder / ROUTES).glob("*.toml")):
        route = load_route(path)
        runs = [_drive(scene, size, route, estimator, noise, start, args.slip)
                for start in range(args.starts)]  # fmt: skip
        run = runs[0]
        for key, label in (("odometry", "odometry alone"), ("estimates", "raw estimates"),
                           ("filter", "filter")):  # fmt: skip
            print(
                f"| {path.name} | {len(run.reached)}/{len(route.waypoints)} | {label} | "
                f"{error_cells(errors(run)[key])} |"
            )
        spread.append((path.name, route, runs))
    print("\nCorrelation of the raw estimates' errors with their own, LAG periods later (each "
          "route's first run; x, y, θ)\n")  # fmt: skip
    print("| route | " + " | ".join(f"{k} ({k * 40} ms)" for k in LAGS) + " |")
    print("|---|" + "--:|" * len(LAGS))
    for name, _, runs in spread:
        cells = [" / ".join(f"{r:.2f}" for r in _autocorrelation(runs[0], k)) for k in LAGS]
        print(f"| {name} | " + " | ".join(cells) + " |")
    if args.starts > 1:
        print(f"\nOver {args.starts} starts (the route's own, then moved by up to "
              f"{START_SHIFT_M * 1e3:.0f} mm and {math.degrees(START_TURN_RAD):.0f}°), mean "
              "position error [mm]: mean ± std (min–max) of the runs\n")  # fmt: skip
        print(
            "| route | reached | relocalized | odometry alone | raw estimates | filter |\n"
            "|---|--:|--:|--:|--:|--:|"
        )
        for name, route, runs in spread:
            reached = sum(len(r.reached) for r in runs)
            errs = [errors(r) for r in runs]
            cells = [_spread([e[k]["pos_mean"] * 1e3 for e in errs])
                     for k in ("odometry", "estimates", "filter")]  # fmt: skip
            print(f"| {name} | {reached}/{len(route.waypoints) * len(runs)} | "
                  f"{sum(r.relocalized for r in runs)} | " + " | ".join(cells) + " |")  # fmt: skip


def _drive(scene, size, route, estimator, noise, start: int, slip: float = 0.0):
    """One run of `route`; `start` > 0 moves the robot's start first, by a draw seeded with it;
    `slip` > 0: the encoders slip, seeded with `start` too."""
    with Sim(scene, image_size=size, supersample=estimator.supersample) as sim:
        encoders = SlippingEncoders(sim.odometry(), slip, seed=start) if slip else None
        if start:
            rng = np.random.default_rng(start)
            dx, dy = rng.uniform(-START_SHIFT_M, START_SHIFT_M, 2)
            p = sim.pose()
            turn = rng.uniform(-START_TURN_RAD, START_TURN_RAD)
            theta = math.remainder(p.theta + turn, math.tau)
            sim.world.set_robot_pose(sim.robot, scenes.Pose2D(p.x + dx, p.y + dy, theta))
        return drive_route(sim, route, local_source(estimator), seconds=300, noise=noise,
                           encoders=encoders)  # fmt: skip


def _autocorrelation(run, lag: int) -> list[float]:
    """Pearson correlation of each raw-estimate error component (x, y, θ) with itself `lag`
    control periods later, over the pairs where both estimates are valid."""
    err = np.full((len(run.samples), 3), np.nan)
    for i, s in enumerate(run.samples):
        if s.estimate is not None and not s.estimate.ambiguous:
            e = s.estimate
            err[i] = (
                e.x - s.true.x,
                e.y - s.true.y,
                math.remainder(e.theta - s.true.theta, math.tau),
            )
    a, b = err[:-lag], err[lag:]
    ok = np.isfinite(a[:, 0]) & np.isfinite(b[:, 0])
    return [float(np.corrcoef(a[ok, k], b[ok, k])[0, 1]) for k in range(3)]


def _spread(values: list[float]) -> str:
    v = np.array(values)
    return f"{v.mean():.1f} ± {v.std(ddof=1):.1f} ({v.min():.1f}–{v.max():.1f})"


if __name__ == "__main__":
    main()
