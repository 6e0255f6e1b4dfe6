"""The ``collect`` and ``dataset`` commands."""

from __future__ import annotations

import argparse
from pathlib import Path

from estimator.dataset import DEFAULT_SIZE
from estimator.sampling import DEFAULT_ROTATIONS, PRESETS, make_spec
from scenes.loader import BUNDLED_SCENE


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``collect`` and ``dataset show`` on the main parser's subcommands."""
    c = sub.add_parser(
        "collect",
        help="render a training dataset the paper's way (grid × headings), resumably",
        description="Collect a dataset: the robot placed on every free spot of a grid, turned "
        "through 360°, one image per heading; or random poses for held-out evaluation. "
        "Rerunning the same command resumes an interrupted collection.",
    )
    c.add_argument("scene", nargs="?", type=Path, default=BUNDLED_SCENE,
                   help="scene folder or scene.xml (default: the bundled scene)")  # fmt: skip
    c.add_argument("--out", type=Path, required=True, help="dataset directory")
    what = c.add_mutually_exclusive_group()
    what.add_argument("--preset", choices=sorted(PRESETS),
                      help="the paper's datasets: A (whole field, 10 mm grid), B1-B4 (100 mm "
                      "square at the centre, 10, 5, 2.5, 1 mm grids)")  # fmt: skip
    what.add_argument("--random", type=int, metavar="N",
                      help="N poses drawn uniformly over the free space and headings")  # fmt: skip
    what.add_argument("--merge", nargs="+", type=Path, metavar="SHARD_DIR",
                      help="join the datasets of --shard 1/N ... N/N into --out")  # fmt: skip
    c.add_argument("--region", nargs=4, type=float, metavar=("X0", "Y0", "X1", "Y1"),
                   help="area to sample, m (default: the whole field)")  # fmt: skip
    c.add_argument("--grid", type=float, metavar="METRES", help="spacing of the grid, m")
    c.add_argument("--rotations", type=int, default=DEFAULT_ROTATIONS, metavar="N",
                   help=f"headings per spot (default {DEFAULT_ROTATIONS})")  # fmt: skip
    c.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")
    c.add_argument("--shard", type=_shard, metavar="K/N",
                   help="collect only part K of N disjoint parts (K = 1..N)")  # fmt: skip
    c.add_argument("--width", type=int, default=DEFAULT_SIZE[0], help="image width, px")
    c.add_argument("--height", type=int, default=DEFAULT_SIZE[1], help="image height, px")
    c.add_argument("--workers", type=int, default=None,
                   help="render processes (default: the CPUs this process may use)")  # fmt: skip
    c.add_argument("--keep-ambiguous", action="store_true",
                   help="keep images without a decodable marker in the training set")  # fmt: skip
    c.add_argument("--renderer", choices=("tiny", "egl"), default="tiny")
    c.add_argument("--quiet", action="store_true", help="no progress bar")
    c.set_defaults(func=_collect)

    d = sub.add_parser("dataset", help="inspect a collected dataset")
    d_sub = d.add_subparsers(dest="dataset_command", required=True, metavar="COMMAND")
    show = d_sub.add_parser("show", help="a contact sheet: sample images and a map of the spots")
    show.add_argument("dataset", type=Path, help="dataset directory")
    show.add_argument("--out", type=Path, required=True, help="output image (PNG)")
    show.add_argument("--samples", type=int, default=24, help="images on the sheet (default 24)")
    show.add_argument("--seed", type=int, default=0, help="which images (default 0)")
    show.set_defaults(func=_show)


def _shard(text: str) -> tuple[int, int]:
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K/N such as 2/8, got {text!r}") from None
    return k, n


def _collect(args: argparse.Namespace) -> int:
    if args.merge:
        from estimator.shards import merge

        count = merge(args.merge, args.out)
        print(f"{args.out}: merged {len(args.merge)} shards, {count} images")
        return 0
    if args.width <= 0 or args.height <= 0:
        raise ValueError(f"--width {args.width} --height {args.height}: expected sizes > 0")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: expected at least 1")
    if args.preset is None and args.random is None and args.grid is None:
        raise ValueError("say what to collect: --preset, --grid (with --region) or --random")
    if args.random is not None and args.random < 1:
        raise ValueError(f"--random {args.random}: expected at least 1 pose")
    import scenes
    from estimator.freespace import free_space

    scene = scenes.load(args.scene, markers=False)
    if scene.camera is None:
        raise ValueError(f"{args.scene}: the scene has no robot camera to collect with")
    spec = make_spec(
        free_space(scene, scene.camera.robot),
        preset=args.preset,
        region=tuple(args.region) if args.region else None,
        grid=args.grid,
        rotations=args.rotations,
        random=args.random or 0,
        seed=args.seed,
        shard=args.shard,
    )
    # Imported once the arguments are checked: `scene info`, --help and mistakes need no
    # PyBullet.
    from estimator.collect import collect, run_with_report

    return run_with_report(
        lambda: collect(
            args.scene,
            args.out,
            spec,
            size=(args.width, args.height),
            workers=args.workers,
            keep_ambiguous=args.keep_ambiguous,
            renderer=args.renderer,
            progress=not args.quiet,
        )
    )


def _show(args: argparse.Namespace) -> int:
    from estimator.contact_sheet import contact_sheet

    contact_sheet(args.dataset, args.out, samples=args.samples, seed=args.seed)
    print(f"wrote {args.out}")
    return 0
