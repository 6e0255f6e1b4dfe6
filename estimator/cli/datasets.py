"""``collect`` (render a dataset, or join its shards) and ``dataset show``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.sampling import DATASET_PRESETS, DEFAULT_ROTATIONS, make_spec
from scenes.camera import RENDERERS
from scenes.cliargs import (
    EXIT_INTERRUPTED,
    UsageError,
    duration_text,
    examples,
    non_negative_int,
    output_file,
    positive_float,
    positive_int,
)
from scenes.loader import BUNDLED_SCENE
from scenes.placement import ATTITUDES

if TYPE_CHECKING:
    from estimator.data.collect import CollectPlan

# A collection of at least this many images to render times a few renders first, to say
# how long it will take (a second or two against minutes); smaller ones only say how many.
ESTIMATE_FROM = 2000


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``collect`` and ``dataset`` on the main parser's subcommands."""
    c = sub.add_parser(
        "collect",
        help="render a training dataset the paper's way (grid × headings), resumably",
        description="Collect a dataset: the robot placed on every free spot of a grid, turned "
        "through 360°, one image per heading; or random poses for held-out evaluation. "
        "Rerunning the same command resumes an interrupted collection. It first says how "
        "many images it will render (and, for large sets, about how long that takes); "
        "--dry-run only says so.",
        epilog=examples(
            "collect --preset B1 --out data/B1",
            "collect --grid 0.05 --rotations 12 --out data/field5cm --dry-run",
            "collect --random 500 --region -0.05 -0.05 0.05 0.05 --seed 1 --out data/B_random",
        ),
    )
    c.add_argument("scene", nargs="?", type=Path, default=BUNDLED_SCENE,
                   help="scene folder or scene.xml (default: the bundled scene)")  # fmt: skip
    c.add_argument("--out", type=Path, required=True,
                   help="dataset directory (an interrupted collection there resumes)")  # fmt: skip
    what = c.add_mutually_exclusive_group()
    what.add_argument("--preset", choices=sorted(DATASET_PRESETS),
                      help="the paper's datasets: A (whole field, 10 mm grid), B1-B4 (100 mm "
                      "square at the centre, 10, 5, 2.5, 1 mm grids)")  # fmt: skip
    what.add_argument("--random", type=positive_int, metavar="N",
                      help="N poses drawn uniformly over the free space and headings")  # fmt: skip
    what.add_argument("--merge", nargs="+", type=Path, metavar="SHARD_DIR",
                      help="join the datasets of --shard 1/N ... N/N into --out")  # fmt: skip
    c.add_argument("--region", nargs=4, type=float, metavar=("X0", "Y0", "X1", "Y1"),
                   help="area to sample, m (default: the whole field, or the "
                   "preset's)")  # fmt: skip
    c.add_argument("--grid", type=positive_float, metavar="METRES",
                   help="spacing of the grid, m (default: the preset's)")  # fmt: skip
    c.add_argument("--rotations", type=positive_int, metavar="N",
                   help=f"headings per spot (default {DEFAULT_ROTATIONS})")  # fmt: skip
    c.add_argument("--seed", type=non_negative_int, default=0, help="seed of --random (default 0)")
    c.add_argument("--shard", type=_shard, metavar="K/N",
                   help="collect only part K of N disjoint parts (K = 1..N)")  # fmt: skip
    c.add_argument("--width", type=positive_int, default=DEFAULT_SIZE[0],
                   help="stored image width, px; 4:3 with --height, as SimTwo's "
                   "frame")  # fmt: skip
    c.add_argument("--height", type=positive_int, default=DEFAULT_SIZE[1],
                   help="stored image height, px")  # fmt: skip
    c.add_argument("--workers", type=positive_int, default=None,
                   help="render processes (default: the CPUs this process may use)")  # fmt: skip
    c.add_argument("--keep-ambiguous", action="store_true",
                   help="keep images without a decodable marker in the training set")  # fmt: skip
    c.add_argument("--renderer", choices=RENDERERS, default="tiny",
                   help="PyBullet's renderer: tiny (TinyRenderer, on the CPU) or egl (OpenGL "
                   "through EGL, on a GPU where there is one)")  # fmt: skip
    c.add_argument("--attitude", choices=ATTITUDES, default="rest",
                   help="the robot as it rests on the floor, as SimTwo's running physics "
                   "holds it (default), or as its scene file places it")  # fmt: skip
    c.add_argument("--supersample", type=positive_int, default=1, metavar="K",
                   help="render each image at K times its width and height and average "
                   "K×K samples per pixel: anti-aliased edges, as SimTwo's multisampled "
                   "viewer draws them, at about K² the render time (default 1)")  # fmt: skip
    c.add_argument("--dry-run", action="store_true",
                   help="say how many images would be rendered and about how long that takes "
                   "(timed on a few renders here), and stop: nothing is written")  # fmt: skip
    c.add_argument("--json", action="store_true",
                   help="print the result as one JSON object (with --dry-run, the plan); "
                   "progress goes to stderr")  # fmt: skip
    c.set_defaults(func=_collect)

    d = sub.add_parser("dataset", help="inspect a collected dataset",
                       epilog=examples("dataset show data/B1 --out B1.png"))  # fmt: skip
    d_sub = d.add_subparsers(dest="dataset_command", required=True, metavar="COMMAND")
    show = d_sub.add_parser(
        "show",
        help="a contact sheet: sample images and a map of the spots",
        epilog=examples("dataset show data/B1 --out B1.png",
                        "dataset show data/B1 --out B1-more.png --samples 48 --seed 1"),
    )  # fmt: skip
    show.add_argument("dataset", type=Path, help="dataset directory")
    show.add_argument("--out", type=output_file(".png"), required=True,
                      help="output image (.png)")  # fmt: skip
    show.add_argument("--samples", type=positive_int, default=24, help="images on the sheet")
    show.add_argument("--seed", type=non_negative_int, default=0, help="which images (default 0)")
    show.set_defaults(func=_show)


def _shard(text: str) -> tuple[int, int]:
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K/N such as 2/8, got {text!r}") from None
    if not 1 <= k <= n:
        raise argparse.ArgumentTypeError(f"expected 1 <= K <= N, got {text}")
    return k, n


def _collect(args: argparse.Namespace) -> int:
    if args.merge:
        return _merge(args)
    _check_collect_options(args)
    if args.width * 3 != args.height * 4:
        print(f"simtwo-bridge collect: warning: {args.width}×{args.height} is not 4:3 as "
              "SimTwo's 640×480 frame and the paper's images: the images keep its field of "
              "view, stretched (non-square pixels)", file=sys.stderr)  # fmt: skip
    import scenes
    from estimator.data.collect import estimate_seconds, plan_collection, run_collection
    from estimator.data.freespace import free_space

    scene = scenes.load(args.scene, markers=False)
    if scene.camera is None:
        raise ValueError(f"{args.scene}: the scene has no robot camera to collect with")
    try:
        spec = make_spec(free_space(scene, scene.camera.robot), preset=args.preset,
                         region=tuple(args.region) if args.region else None, grid=args.grid,
                         rotations=args.rotations or DEFAULT_ROTATIONS, random=args.random or 0,
                         seed=args.seed, shard=args.shard)  # fmt: skip
    except ValueError as e:  # a flag's value that makes no sense: make_spec names it
        raise UsageError(str(e)) from e
    plan = plan_collection(args.scene, args.out, spec, size=(args.width, args.height),
                           keep_ambiguous=args.keep_ambiguous, renderer=args.renderer,
                           attitude=args.attitude, supersample=args.supersample)  # fmt: skip
    timed = args.dry_run or plan.todo >= ESTIMATE_FROM
    seconds = estimate_seconds(plan, args.workers) if timed else None
    if args.dry_run:
        print(json.dumps(_plan_json(plan, args.workers, seconds)) if args.json
              else _plan_text(plan, args.workers, seconds))  # fmt: skip
        return 0
    if not args.quiet:  # before the renders start: what is asked for may be a lot
        print(_plan_text(plan, args.workers, seconds), file=sys.stderr, flush=True)
    try:
        result = run_collection(plan, workers=args.workers, progress=not args.quiet)
    except KeyboardInterrupt:
        print("\ninterrupted: what is written is kept; rerun the same command to resume",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    kept = result.images if args.keep_ambiguous else result.images - result.ambiguous
    if args.json:
        print(json.dumps({"folder": str(result.folder), "images": result.images,
                          "rendered": result.rendered, "resumed": result.images - result.rendered,
                          "ambiguous": result.ambiguous, "kept": kept,
                          "seconds": round(result.seconds, 3)}))  # fmt: skip
    else:
        rate = result.rendered / result.seconds if result.seconds > 0 else 0.0
        print(
            f"{result.folder}: {result.images} images ({result.ambiguous} ambiguous), "
            f"{result.rendered} rendered now in {result.seconds:.1f} s ({rate:.1f} images/s)"
        )
    return 0


def _check_collect_options(args: argparse.Namespace) -> None:
    """UsageError for a collect command line that does not say what to collect, or says it
    twice."""
    if args.preset is None and args.random is None and args.grid is None:
        raise UsageError("say what to collect: --preset, --grid (with --region) or --random; "
                         "or --merge SHARD_DIR... to join shards")  # fmt: skip
    if args.random is not None:
        given = [f for f, v in (("--grid", args.grid), ("--rotations", args.rotations)) if v]
        if given:
            raise UsageError(f"--random draws positions and headings: leave out "
                             f"{' and '.join(given)}")  # fmt: skip


def _merge(args: argparse.Namespace) -> int:
    from estimator.data.dataset import read_dataset_json
    from estimator.data.shards import merge

    spec_flags = {"--shard": args.shard, "--region": args.region, "--grid": args.grid,
                  "--rotations": args.rotations, "--dry-run": args.dry_run}  # fmt: skip
    given = [flag for flag, value in spec_flags.items() if value]
    if given:
        raise UsageError(f"--merge joins finished shards as they are: leave out "
                         f"{', '.join(given)}")  # fmt: skip
    count = merge(args.merge, args.out)
    if args.json:
        info = read_dataset_json(args.out)
        ambiguous = info["counts"]["ambiguous"]
        kept = count if info.get("keep_ambiguous") else count - ambiguous
        print(json.dumps({"folder": str(args.out), "images": count, "ambiguous": ambiguous,
                          "kept": kept, "merged": len(args.merge)}))  # fmt: skip
    else:
        print(f"{args.out}: merged {len(args.merge)} shards, {count} images")
    return 0


def _plan_json(plan: CollectPlan, workers: int | None, seconds: float | None) -> dict:
    from estimator.data.collect import worker_count

    return {"folder": str(plan.folder), "poses": len(plan.jobs), "done": plan.done,
            "to_render": plan.todo, "workers": worker_count(workers, plan.todo),
            "estimated_seconds": None if seconds is None else round(seconds, 1),
            "dry_run": True}  # fmt: skip


def _plan_text(plan: CollectPlan, workers: int | None, seconds: float | None) -> str:
    """One line: how many images a collection renders, and about how long it takes."""
    d = _plan_json(plan, workers, seconds)
    there = f" ({plan.done:,} of {len(plan.jobs):,} already there)" if plan.done else ""
    workers = f"{d['workers']} worker{'s' * (d['workers'] != 1)}"
    line = f"{plan.folder}: {plan.todo:,} images to render{there}, {workers}"
    if seconds is not None and plan.todo:
        line += f"; about {duration_text(seconds)} (an estimate, timed on a few renders here)"
    return line


def _show(args: argparse.Namespace) -> int:
    from estimator.data.contact_sheet import contact_sheet

    contact_sheet(args.dataset, args.out, samples=args.samples, seed=args.seed)
    print(f"wrote {args.out}")
    return 0
