"""The estimator's commands: ``collect``, ``dataset``, ``train``, ``evaluate``, ``predict``,
``export`` and ``compare``."""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from estimator import options
from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.sampling import DATASET_PRESETS, DEFAULT_ROTATIONS, make_spec
from scenes.camera import RENDERERS
from scenes.loader import BUNDLED_SCENE
from scenes.placement import ATTITUDES

if TYPE_CHECKING:
    from estimator.evaluation.compare import RouteDriver
    from estimator.model.heads import HeadSpec


def add_commands(
    sub: argparse._SubParsersAction, *, route_driver: RouteDriver | None = None
) -> None:
    """Register the estimator's commands on the main parser's subcommands. `route_driver`
    drives ``compare --route`` in a sim (the estimator has none of its own)."""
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
    what.add_argument("--preset", choices=sorted(DATASET_PRESETS),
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
    c.add_argument("--renderer", choices=RENDERERS, default="tiny")
    c.add_argument("--attitude", choices=ATTITUDES, default="rest",
                   help="the robot as it rests on the floor, as SimTwo's running physics "
                   "holds it (default), or as its scene file places it")  # fmt: skip
    c.add_argument("--supersample", type=int, default=1, metavar="K",
                   help="render each image at K times its width and height and average "
                   "K×K samples per pixel: anti-aliased edges, as SimTwo's multisampled "
                   "viewer draws them, at about K² the render time (default 1)")  # fmt: skip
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
    _add_model_commands(sub, route_driver)


def _add_model_commands(sub: argparse._SubParsersAction, route_driver: RouteDriver | None) -> None:
    t = sub.add_parser(
        "train",
        help="train the pose CNN on a dataset with the paper's protocol",
        description="Train the position and orientation heads on a dataset: features of the "
        "frozen backbone are cached in DATASET/features/, the usable images are split 80/10/10 "
        "and the whole procedure is repeated --repeats times (mean ± std in the report). The "
        "first repetition's model is saved in --out. Ctrl-C (or SIGINT or SIGTERM) after the "
        "first epoch stops the training and saves the best epoch so far (exit status 130).",
    )
    t.add_argument("dataset", type=Path, help="dataset directory")
    t.add_argument("--out", type=Path, required=True, help="model directory to write")
    t.add_argument("--preset", choices=options.TRAINING_PRESETS,
                   help="paper: VGG16 + the paper's head and protocol; default: "
                   "EfficientNet-Lite0, spatial head, θ on the circle (default)")  # fmt: skip
    t.add_argument("--init", type=Path, metavar="MODEL_DIR",
                   help="start from this model's weights instead of random ones (a warm start, "
                   "e.g. on re-rendered data); its configuration is the default of every "
                   "option, and its architecture cannot change (--finetune, --reduce and "
                   "--hidden may grow it)")  # fmt: skip
    t.add_argument("--target", choices=("position", "orientation", "both"), default="both")
    t.add_argument("--repeats", type=int, help="random splits (default 3)")
    t.add_argument("--weights", type=Path,
                   help="backbone weights (state_dict file); required for the paper preset: "
                   "VGG16 in torchvision's layout")  # fmt: skip
    t.add_argument("--backbone", choices=options.BACKBONE_NAMES,
                   help="default: the preset's (vgg16 for paper, with Keras' preprocessing; "
                   "vgg16_torchvision for torchvision's own VGG16 weights)")  # fmt: skip
    t.add_argument("--finetune", type=int, nargs="?", const=2, default=None, metavar="BLOCKS",
                   help="also train the last BLOCKS backbone blocks (default 2)")  # fmt: skip
    t.add_argument("--augment", type=int, metavar="COPIES",
                   help="also train on COPIES perturbed copies of each training image "
                   "(brightness, contrast, blur, noise, occlusion, JPEG; default 0)")  # fmt: skip
    t.add_argument("--head", choices=options.HEADS, help="head (default: the preset's)")
    t.add_argument("--reduce", type=int, metavar="CHANNELS",
                   help="channels the spatial head reduces the feature map to (default 64, or "
                   "the --init model's)")  # fmt: skip
    t.add_argument("--hidden", type=int, metavar="UNITS",
                   help="hidden units of the spatial or pooled head (default 256, or the --init "
                   "model's); with --init, a wider head than its model's (--reduce too) "
                   "grows, keeping what it computes")  # fmt: skip
    t.add_argument("--skip", type=int, metavar="CHANNELS",
                   help="channels the spatial head also reduces the backbone's stride-16 map to, "
                   "beside the last map (default 0: none, or the --init model's); with --init, "
                   "a model without it gains it, keeping what it computes")  # fmt: skip
    t.add_argument("--loss", choices=options.LOSSES, help="training loss (default: the preset's)")
    t.add_argument("--dropout", type=float, metavar="P",
                   help="the head's dropout probability (default: the preset's, 0.2 paper, 0 "
                   "default); it has no weights, so a warm start may change it")  # fmt: skip
    t.add_argument("--weight-decay", type=float, metavar="W",
                   help="AdamW's decoupled weight decay on the weight matrices and kernels, "
                   "per unit learning rate (default 0: Adam)")  # fmt: skip
    t.add_argument("--epochs", type=int, help="at most this many epochs (default 200)")
    t.add_argument("--batch-size", type=int, help="default: the preset's (32 paper, 64 default)")
    t.add_argument("--lr", type=float, help="initial learning rate (default: the preset's)")
    t.add_argument("--seed", type=int, help="seed of the first split (default 0)")
    t.add_argument("--keep-ambiguous", action="store_true", default=None,
                   help="train on images without a decodable marker too")  # fmt: skip
    t.add_argument("--quiet", action="store_true", help="no progress bars")
    t.set_defaults(func=_train)

    e = sub.add_parser(
        "evaluate",
        help="the paper's metrics of a model on datasets (Table 1 / Table 2), with plots",
        description="Evaluate a model on datasets: on its training dataset, or another render "
        "of its poses, the saved model's held-out test images; on others, every usable image. "
        "Writes report.md, metrics.json and plots.",
    )
    e.add_argument("model", type=Path, help="model directory")
    e.add_argument("datasets", type=Path, nargs="+", help="dataset directories")
    e.add_argument("--out", type=Path, help="report directory (default MODEL/eval-DATASET)")
    e.add_argument("--json", action="store_true", help="print metrics.json instead of tables")
    e.add_argument("--keep-ambiguous", action="store_true", default=None,
                   help="also evaluate images without a decodable marker")  # fmt: skip
    e.add_argument("--part", choices=options.PARTS, default="test",
                   help="on the training dataset (or a re-render of its poses), which part of "
                   "the model's split to score: train shows how closely it fits what it "
                   "learnt (default test)")  # fmt: skip
    e.add_argument("--fuse-markers", action="store_true",
                   help="score the model's poses fused with the analytic marker method's "
                   "where they agree, as serve --fuse-markers answers")  # fmt: skip
    e.add_argument("--quiet", action="store_true", help="no progress bars")
    e.set_defaults(func=_evaluate)

    p = sub.add_parser("predict", help="estimate the robot pose seen in camera images")
    p.add_argument("model", type=Path, help="model directory")
    p.add_argument("images", type=Path, nargs="+", help="RGB images (PNG, JPEG)")
    p.add_argument("--json", action="store_true", help="one JSON object per line")
    p.set_defaults(func=_predict)

    x = sub.add_parser("export", help="write the whole pose model as ONNX")
    x.add_argument("model", type=Path, help="model directory")
    x.add_argument("--onnx", type=Path, required=True, help="ONNX file to write")
    x.set_defaults(func=_export)

    c = sub.add_parser(
        "compare",
        help="the CNN against the marker baselines on the same test images, with robustness",
        description="Compare pose methods on one dataset, as the paper's Table 1 with a row "
        "per method: the paper's reported figures; the analytic ArUco baseline (known marker "
        "poses); a learnt marker map; a random forest on marker features; and each --model. "
        "The baselines are trained and tested on --repeats random splits, the first of which "
        "is the first model's own test split. Also: off-grid datasets, perturbed images, "
        "marker pose errors, and with --route the filter along a route in the Python sim. "
        "Writes comparison.md, comparison.json, robustness.png and the first split's baselines "
        "(usable as MODEL in evaluate, serve and sim) into --out.",
    )
    c.add_argument("dataset", type=Path, help="dataset directory (split into train and test)")
    c.add_argument("heldout", type=Path, nargs="*", help="off-grid datasets to test on too")
    c.add_argument("--model", type=Path, action="append", default=[], metavar="MODEL_DIR",
                   help="a CNN model directory to compare (repeatable)")  # fmt: skip
    c.add_argument("--out", type=Path, required=True, help="output directory")
    c.add_argument("--repeats", type=int, default=3, help="random splits (default 3)")
    c.add_argument("--seed", type=int, default=0, help="seed of the first split (default 0)")
    c.add_argument("--trees", type=int, default=100, help="trees of the forest (default 100)")
    c.add_argument("--route", type=Path,
                   help="also drive this route (TOML) in the Python sim with each model and the "
                   "analytic baseline, behind the pose filter")  # fmt: skip
    c.add_argument("--robust-images", type=int, default=300, metavar="N",
                   help="first-split test images to perturb, drawn at random "
                   "(default 300)")  # fmt: skip
    c.add_argument("--fuse-markers", action="store_true",
                   help="also score each --model fused with the analytic marker method, as "
                   "serve --fuse-markers answers")  # fmt: skip
    c.add_argument("--quiet", action="store_true", help="no progress bars")
    c.set_defaults(func=_compare, route_driver=route_driver)


def _train(args: argparse.Namespace) -> int:
    from estimator.evaluation.results import save_training
    from estimator.training.config import resolve_config
    from estimator.training.train import train
    from estimator.training.warm_start import init_config

    if args.repeats is not None and args.repeats < 1:
        raise ValueError(f"--repeats {args.repeats}: expected at least 1")
    if args.epochs is not None and args.epochs < 1:
        raise ValueError(f"--epochs {args.epochs}: expected at least 1")
    overrides = {
        "targets": None if args.target == "both" else (args.target,),
        "repeats": args.repeats,
        "weights": str(args.weights) if args.weights else None,
        "backbone": args.backbone,
        "tail_blocks": args.finetune,
        "loss": args.loss,
        "max_epochs": args.epochs,
        "augment": args.augment,
        "weight_decay": args.weight_decay,
        "batch_size": args.batch_size,
        "lr": args.lr,
        "seed": args.seed,
        "keep_ambiguous": args.keep_ambiguous,
    }
    if args.init is not None:
        if args.preset is not None or args.head:
            raise ValueError("--init takes the preset and head of its model: leave out "
                             "--preset and --head")  # fmt: skip
        config = init_config(args.init, **overrides)
        sizes = (args.reduce, args.hidden, args.skip)
        if any(v is not None for v in sizes):  # checked against the model's
            config = init_config(args.init, **overrides, head=_sized(config.head, args))
    else:
        config = resolve_config(args.preset or "default", **overrides)
        if args.head:
            config = replace(config, head=replace(config.head, kind=args.head))
        config = replace(config, head=_sized(config.head, args))
    if args.dropout is not None:
        config = replace(config, head=replace(config.head, dropout=args.dropout))
    with _stopped_by_signals():
        result = train(args.dataset, config, progress=not args.quiet)
    out = save_training(result, args.out, progress=not args.quiet)
    print((out / "report.md").read_text().split("## Error distribution")[0].rstrip())
    print(f"\nwrote {out}")
    if result.interrupted:
        print("interrupted: the model holds the best epoch before the interruption",
              file=sys.stderr)  # fmt: skip
        return 130
    return 0


def _sized(head: HeadSpec, args: argparse.Namespace) -> HeadSpec:
    """`head` with the --reduce, --hidden and --skip given; ValueError for one it has no use
    for (HeadSpec refuses --skip on a head other than the spatial one)."""
    if args.hidden is not None and head.kind == "paper":
        raise ValueError("--hidden: the paper's head has fixed layers (4096, 4096, 1072)")
    if args.reduce is not None and head.kind != "spatial":
        raise ValueError(f"--reduce: only the spatial head reduces channels, not {head.kind}")
    return replace(head, reduce=head.reduce if args.reduce is None else args.reduce,
                   hidden=head.hidden if args.hidden is None else args.hidden,
                   skip=head.skip if args.skip is None else args.skip)  # fmt: skip


@contextlib.contextmanager
def _stopped_by_signals() -> Iterator[None]:
    """SIGTERM, and SIGINT also where the shell started the job ignoring it (``cmd &``), stop
    a training as Ctrl-C does: the best epoch is kept. Both are restored afterwards, so a
    signal while the model is written does not cut it short."""

    def stop(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set handlers
        return
    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _evaluate(args: argparse.Namespace) -> int:
    import json

    from estimator.evaluation.evaluate import ANSWERED, evaluate
    from estimator.evaluation.report import table1, table2
    from estimator.metrics import summarize

    evals, content = evaluate(
        args.model, args.datasets, args.out, keep_ambiguous=args.keep_ambiguous,
        progress=not args.quiet, part=args.part, fuse_markers=args.fuse_markers,
    )  # fmt: skip
    if args.json:
        print(json.dumps(content, indent=1))
        return 0
    summaries = {e.name: summarize([e.metrics]) for e in evals}
    answered = content["runs_info"].get(ANSWERED, {})
    for e in evals:
        part = {None: "usable images", "test": "held-out test images",
                "validation": "validation images", "train": "training images"}[e.part]  # fmt: skip
        if e.name in answered:
            share = answered[e.name]
            print(f"{e.name}: a pose for {len(e.files)} of {round(len(e.files) / share)} {part} "
                  f"({share:.1%}); metrics over those")  # fmt: skip
        else:
            print(f"{e.name}: {len(e.files)} {'all ' * (e.part is None)}{part}")
        if e.fused is not None:
            print(f"  fused: {e.fused} of them averaged with the markers' pose")
    if len(evals) == 1:
        print(table1(summaries[evals[0].name], f"{evals[0].name}", format="text"))
    else:
        print(table2(summaries, format="text"))
    return 0


def _predict(args: argparse.Namespace) -> int:
    import json
    import math

    from estimator.data.images import load_image
    from estimator.model.inference import PoseEstimator

    estimator = PoseEstimator.load(args.model)
    if not args.json:
        print("image\tx_m\ty_m\ttheta_deg\tmarkers\tambiguous")
    for path in args.images:
        est = estimator.predict(load_image(path))
        if args.json:
            print(json.dumps({"image": str(path), "x": est.x, "y": est.y, "theta": est.theta,
                              "markers": est.markers, "ambiguous": est.ambiguous}))  # fmt: skip
        else:
            print(f"{path}\t{est.x:.4f}\t{est.y:.4f}\t{math.degrees(est.theta):.2f}\t"
                  f"{est.markers}\t{int(est.ambiguous)}")  # fmt: skip
    return 0


def _export(args: argparse.Namespace) -> int:
    from estimator.model.export import export_onnx

    export_onnx(args.model, args.onnx)
    print(f"wrote {args.onnx}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from estimator.evaluation.compare import compare

    if args.repeats < 1:
        raise ValueError(f"--repeats {args.repeats}: expected at least 1")
    compare(args.dataset, args.heldout, args.model, args.out, repeats=args.repeats,
            seed=args.seed, trees=args.trees, route=args.route, route_driver=args.route_driver,
            robust_images=args.robust_images, fuse_markers=args.fuse_markers,
            progress=not args.quiet)  # fmt: skip
    text = (args.out / "comparison.md").read_text()
    print(text.split("\n## ")[0].rstrip())
    print(f"\nwrote {args.out}/comparison.md, comparison.json, robustness.png")
    return 0


def _shard(text: str) -> tuple[int, int]:
    try:
        k, n = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected K/N such as 2/8, got {text!r}") from None
    return k, n


def _collect(args: argparse.Namespace) -> int:
    if args.merge:
        from estimator.data.shards import merge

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
    from estimator.data.freespace import free_space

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
    from estimator.data.collect import collect, run_with_report

    return run_with_report(
        lambda: collect(
            args.scene,
            args.out,
            spec,
            size=(args.width, args.height),
            workers=args.workers,
            keep_ambiguous=args.keep_ambiguous,
            renderer=args.renderer,
            attitude=args.attitude,
            supersample=args.supersample,
            progress=not args.quiet,
        )
    )


def _show(args: argparse.Namespace) -> int:
    from estimator.data.contact_sheet import contact_sheet

    contact_sheet(args.dataset, args.out, samples=args.samples, seed=args.seed)
    print(f"wrote {args.out}")
    return 0
