"""The ``sim`` command: drive a route in the Python sim, localized by the estimator, and
write the trajectory, a plot of the paths and a summary of the errors."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from estimator.device import DEVICE_HELP, device_spec
from scenes.cliargs import UsageError, examples, positive_float, positive_int


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``sim`` on the main parser's subcommands."""
    s = sub.add_parser(
        "sim",
        help="drive a route in the Python sim, localized by the pose estimator",
        description="Simulate the scene's camera robot in PyBullet with SimTwo's motor model "
        "and control loop, follow a route steering by the pose filter (odometry fused with the "
        "estimator's poses), and write trajectory.csv, paths.png and summary.md to --out. "
        "Exit status 1 when the route was not finished in time.",
        epilog=examples(
            "sim",
            "sim --route scenes/robotatfactory4/routes/warehouses.toml --out out/warehouses",
            "sim path/to/scene --model analytic --route my-route.toml --json",
        ),
    )
    s.add_argument("scene", nargs="?", type=Path, default=None,
                   help="scene folder or scene.xml (default: the bundled scene)")  # fmt: skip
    s.add_argument("--model", type=Path, default=None,
                   help="model directory (default: the one shipped with the bundled scene, for "
                   "the bundled scene), a baseline directory (simtwo-bridge compare) or "
                   "analytic: run with --estimator local; its test errors set the filter's "
                   "estimate noise either way")  # fmt: skip
    s.add_argument("--fuse-markers", action="store_true",
                   help="with --estimator local, average the CNN's pose with the scene's "
                   "markers' where they agree (as serve --fuse-markers)")  # fmt: skip
    s.add_argument("--device", type=device_spec, default="auto",
                   help=DEVICE_HELP + "; with --estimator local, the model runs in onnxruntime, "
                   "on CUDA with the onnxruntime-gpu package (as serve --device)")  # fmt: skip
    s.add_argument("--route", type=Path, default=None,
                   help="route file (TOML; default: the scene's routes/tour.toml)")  # fmt: skip
    s.add_argument("--estimator", default="local", metavar="local|udp://…|tcp://…",
                   help="local: the model in this process (default); udp://HOST:PORT: a bridge, "
                   "sent the true pose to render (co-simulation); tcp://HOST:PORT: a bridge, "
                   "sent the camera image")  # fmt: skip
    s.add_argument("--seconds", type=positive_float, default=120.0,
                   help="simulated time at most, s")  # fmt: skip
    s.add_argument("--frame-every", type=positive_int, default=1, metavar="N",
                   help="take a camera frame every N control periods, for the estimator and "
                   "--publish-camera (default 1: 25 frames/s at SimTwo's 40 ms)")  # fmt: skip
    s.add_argument(
        "--publish-camera",
        default=None,
        metavar="ENDPOINT",
        help="also publish the camera in SimTwo's format, e.g. tcp://127.0.0.1:9899",
    )
    s.add_argument("--out", type=Path, default=Path("out/sim"), help="output folder")
    s.add_argument("--json", action="store_true",
                   help="print the summary (summary.json) as one JSON object instead of the "
                   "table")  # fmt: skip
    s.set_defaults(func=_sim)


def _sim(args: argparse.Namespace) -> int:
    import scenes
    from estimator.markers.baselines import is_baseline, load_estimator
    from estimator.model.inference import BUNDLED_MODEL
    from scenes.camera import SIMTWO_FRAME
    from sim.camera_publisher import CameraPublisher
    from sim.closed_loop import bridge_source, drive_route, local_source
    from sim.report import summary_text, write_outputs
    from sim.route import load_route, scene_route
    from sim.simulator import Sim

    scene = scenes.load(args.scene if args.scene is not None else scenes.BUNDLED_SCENE)
    if args.model is None and scene.folder == scenes.BUNDLED_SCENE:
        args.model = BUNDLED_MODEL
    route_file = args.route or scene_route(scene)
    if args.route is None and not route_file.is_file():
        raise UsageError(f"{scene.folder} has no route (routes/{route_file.name}): pass "
                         "--route ROUTE.toml, a TOML file of [[waypoint]] x, y in m")  # fmt: skip
    route = load_route(route_file)
    client = None
    noise = None
    estimator = None
    if args.estimator == "local":
        if args.model is None:
            raise UsageError(f"no model is shipped for {scene.folder}: pass --model MODEL_DIR "
                             "(a trained model directory), or --model analytic to localize by "
                             "the scene's markers")  # fmt: skip
        estimator = load_estimator(args.model, scene, runtime="onnx", device=args.device)
        if args.fuse_markers:
            from estimator.markers.fusion import with_markers

            estimator = with_markers(estimator, scene)
    elif args.fuse_markers:
        raise UsageError("--fuse-markers fuses in this process: it needs --estimator local")
    if args.model is not None:
        from estimator.model.modeldir import read_model_info
        from estimator.tracking.ekf import noise_for_model

        if estimator is not None:
            metrics = estimator.metrics
        elif is_baseline(args.model):
            metrics = load_estimator(args.model, scene).metrics
        else:  # no need to load a network the bridge runs
            metrics = read_model_info(args.model).metrics
        noise = noise_for_model(metrics)
    supersample = 1
    if estimator is not None:
        source = local_source(estimator)
        size, supersample = estimator.input_size, estimator.supersample
    elif args.estimator.startswith(("udp://", "tcp://")):
        from bridge.client import Client

        client = Client(args.estimator, timeout=5.0)
        source = bridge_source(client)
        size = SIMTWO_FRAME
    else:
        raise UsageError(f"--estimator {args.estimator!r}: use local, udp://HOST:PORT or "
                         "tcp://HOST:PORT")  # fmt: skip
    publisher = CameraPublisher(args.publish_camera) if args.publish_camera else None
    if publisher is not None:
        size = SIMTWO_FRAME  # what SimTwo's Cameras window sends
    args.out.mkdir(parents=True, exist_ok=True)
    bar = tqdm(total=round(args.seconds, 1), unit="sim s", disable=args.quiet, file=sys.stderr)
    try:
        with Sim(scene, image_size=size, supersample=supersample) as sim:

            def progress(sample) -> None:
                bar.update(round(sample.t, 1) - bar.n)  # tqdm throttles the redraws
                if publisher is not None and sim.calls % args.frame_every == 0:
                    publisher.publish(sim.camera())

            run = drive_route(sim, route, source, seconds=args.seconds, noise=noise,
                              frame_every=args.frame_every, progress=progress)  # fmt: skip
    finally:
        bar.close()
        if client is not None:
            client.close()
        if publisher is not None:
            publisher.close()
    summary = write_outputs(run, scene, args.out)
    if args.json:
        print(json.dumps({**summary, "complete": run.complete, "out": str(args.out)}))
    else:
        print(summary_text(run, summary))
        print(f"wrote {args.out}/trajectory.csv, paths.png, summary.md")
    return 0 if run.complete else 1
