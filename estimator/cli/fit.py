"""``fit``: from a SimTwo scene to a pose model in one command, within a time budget."""

from __future__ import annotations

import argparse
import errno
import json
import sys
from pathlib import Path

from estimator.cli import chatter
from estimator.device import DEVICE_HELP, device_spec
from scenes.camera import RENDERERS
from scenes.cliargs import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    duration,
    duration_text,
    examples,
    non_negative_int,
    positive_int,
)
from scenes.loader import BUNDLED_SCENE

DEFAULT_BUDGET = "1h"  # a laptop's evening; the figures for 30 min to 2 h: docs/benchmarks.md


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``fit`` on the main parser's subcommands."""
    f = sub.add_parser(
        "fit",
        help="render, train and evaluate a pose model for a scene, within a time budget",
        description="Fit a pose model to a SimTwo scene in one command: a short calibration "
        "of this machine, then renders of random poses with the robot at rest, two training "
        "stages fine-tuning EfficientNet-Lite0's last blocks, and an evaluation on off-grid "
        "poses that no stage saw, sized so that the whole takes about --budget. It prints "
        "its plan first. Interrupted, the same command continues where it stopped "
        "(renders, finished stages and the last epoch are kept); a changed scene, --budget, "
        "--seed or --region is refused. The model directory is an ordinary one: evaluate, "
        "serve, sim, pascal run and export take it.",
        epilog=examples(
            "fit --out models/field --budget 90m",
            "fit ../scenes/RobotFactoryPro2022 --out models/pro2022 --budget 2h --device cuda",
            "fit --out models/corner --region -0.5 -0.5 0.5 0.5 --budget 20m --dry-run",
        ),
    )
    f.add_argument(
        "scene",
        nargs="?",
        type=Path,
        default=BUNDLED_SCENE,
        help="SimTwo scene folder (default: the bundled RobotAtFactory 4.0 scene)",
    )
    f.add_argument("--out", type=Path, required=True, metavar="MODEL_DIR",
                   help="model directory to write")  # fmt: skip
    f.add_argument(
        "--budget",
        type=duration,
        default=DEFAULT_BUDGET,
        metavar="DURATION",
        help="wall time for the whole fit, renders included: 90m, 2h, 1h30m",
    )
    f.add_argument("--device", type=device_spec, default="auto", help=DEVICE_HELP)
    f.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="render processes (default: the CPUs this process may use)",
    )
    f.add_argument(
        "--renderer",
        choices=("auto", *RENDERERS),
        default="auto",
        help="PyBullet's renderer for the renders: auto times each one that loads "
        "here (TinyRenderer on the CPU, EGL on a GPU) and takes the faster",
    )
    f.add_argument("--data", type=Path, metavar="DIR",
                   help="folder for the renders, stages and checkpoints (default: "
                        "MODEL_DIR-data beside the model directory)")  # fmt: skip
    f.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed of the poses and the training"
    )
    f.add_argument(
        "--region",
        nargs=4,
        type=float,
        metavar=("X0", "Y0", "X1", "Y1"),
        help="fit to this part of the field only, in metres (default: all of it)",
    )
    f.add_argument(
        "--dry-run",
        action="store_true",
        help="calibrate and print the plan, then stop (nothing is written)",
    )
    f.add_argument(
        "--json",
        action="store_true",
        help="print the result (off-grid metrics, stages) as JSON on stdout",
    )
    f.set_defaults(func=_fit)


def _fit(args: argparse.Namespace) -> int:
    from estimator.fit.run import FitInterrupted, FitRequest, default_data, run_fit

    log = chatter(args)
    region = tuple(args.region) if args.region else None
    if args.dry_run:
        return _dry_run(args, region, log)
    request = FitRequest(args.scene, args.out, args.data or default_data(args.out), args.budget,
                         args.seed, region, args.device, args.workers, args.renderer,
                         not args.quiet, log)  # fmt: skip
    try:
        result = run_fit(request)
    except FitInterrupted as e:
        print(f"\n{e}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as e:
        if e.errno != errno.ENOSPC:
            raise
        print(f"simtwo-bridge: error: {e}: no space left on the disk. What is written is "
              f"kept in {request.data}; free some space and rerun the same command to "
              "continue", file=sys.stderr)  # fmt: skip
        return EXIT_FAILURE
    m = result.offgrid
    if args.json:
        print(json.dumps({"model_dir": str(result.model_dir.resolve()),
                          "data": str(request.data.resolve()), "offgrid": m,
                          "elapsed_s": round(result.elapsed_s, 1), "resumed": result.resumed,
                          "budget_s": result.plan.budget_s, "stages": result.stages},
                         indent=1))  # fmt: skip
        return 0
    print(f"off the grid ({m['n']} poses): MAE x {m['x.mae'] * 1e3:.1f} mm, "
          f"y {m['y.mae'] * 1e3:.1f} mm, θ {m['theta.mae']:.2f}° "
          "(the paper's whole field: 10.0 / 7.0 mm, 6.05°)")  # fmt: skip
    print(f"wrote {result.model_dir} (report.md) in {duration_text(result.elapsed_s)}")
    return 0


def _dry_run(args: argparse.Namespace, region: tuple | None, log) -> int:
    from estimator.fit.calibrate import calibrate
    from estimator.fit.plan import make_plan, plan_text
    from estimator.fit.run import renderers

    cal = calibrate(args.scene, region, device=args.device, workers=args.workers,
                    renderers=renderers(args.renderer), log=log)  # fmt: skip
    plan = make_plan(args.budget, cal, args.seed)
    print(json.dumps(plan.to_dict(), indent=1) if args.json else plan_text(plan))
    return 0
