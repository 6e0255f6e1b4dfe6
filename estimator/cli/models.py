"""``train``, ``evaluate``, ``predict``, ``export`` and ``compare``: the pose models."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from estimator import options
from estimator.cli import chatter
from estimator.device import DEVICE_HELP, device_spec
from scenes.cliargs import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    UsageError,
    examples,
    non_negative_float,
    non_negative_int,
    output_file,
    positive_float,
    positive_int,
)

if TYPE_CHECKING:
    from estimator.evaluation.compare import RouteDriver


def add_commands(sub: argparse._SubParsersAction, route_driver: RouteDriver | None) -> None:
    """Register the model commands on the main parser's subcommands; `route_driver` as for
    `estimator.cli.add_commands`."""
    t = sub.add_parser(
        "train",
        help="train the pose CNN on a dataset with the paper's protocol",
        description="Train the position and orientation heads on a dataset: features of the "
        "frozen backbone are cached in DATASET/features/, the usable images are split 80/10/10 "
        "and the whole procedure is repeated --repeats times (mean ± std in the report). The "
        "first repetition's model is saved in --out, with train_log.csv (each epoch's losses "
        "and validation MAE, written as the training goes) and training.png. Ctrl-C (or "
        "SIGINT or SIGTERM) after the first epoch stops the training and saves the best epoch "
        "so far (exit status 130). While it trains, --out holds checkpoint.pt, the last "
        "epoch's state: run the same command again after an interruption (Ctrl-C, a killed "
        "process) and it resumes there; it is deleted once the model is saved. Under torchrun "
        "(torchrun --nproc-per-node N -m simtwo_bridge train ...) each process trains on its "
        "share of every batch and the first writes.",
        epilog=examples(
            "train data/B1 --out models/B1",
            "train data/B1 --out models/B1 --device cuda --schedule cosine --epochs 60",
            "train data/B1 --out models/B1-pos --target position --repeats 1 --epochs 40 --json",
            "train data/B3 --init models/B1 --finetune 1 --lr 3e-4 --out models/B3",
        ),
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
    t.add_argument("--target", choices=("position", "orientation", "both"), default="both",
                   help="what the model estimates: position (x, y), orientation (θ) or "
                   "both")  # fmt: skip
    t.add_argument("--repeats", type=positive_int, help="random splits (default 3)")
    t.add_argument("--weights", type=Path,
                   help="backbone weights (state_dict file); required for the paper preset: "
                   "VGG16 in torchvision's layout")  # fmt: skip
    t.add_argument("--backbone", choices=options.BACKBONE_NAMES,
                   help="default: the preset's (vgg16 for paper, with Keras' preprocessing; "
                   "vgg16_torchvision for torchvision's own VGG16 weights)")  # fmt: skip
    t.add_argument("--finetune", type=non_negative_int, nargs="?", const=2, default=None,
                   metavar="BLOCKS",
                   help="also train the last BLOCKS backbone blocks (2 when BLOCKS is left "
                   "out; default: none, or the --init model's)")  # fmt: skip
    t.add_argument("--augment", type=non_negative_int, metavar="COPIES",
                   help="also train on COPIES perturbed copies of each training image "
                   "(brightness, contrast, blur, noise, occlusion, JPEG; default 0)")  # fmt: skip
    t.add_argument("--head", choices=options.HEADS, help="head (default: the preset's)")
    t.add_argument("--reduce", type=positive_int, metavar="CHANNELS",
                   help="channels the spatial head reduces the feature map to (default 64, or "
                   "the --init model's)")  # fmt: skip
    t.add_argument("--hidden", type=positive_int, metavar="UNITS",
                   help="hidden units of the spatial or pooled head (default 256, or the --init "
                   "model's); with --init, a wider head than its model's (--reduce too) "
                   "grows, keeping what it computes")  # fmt: skip
    t.add_argument("--skip", type=non_negative_int, metavar="CHANNELS",
                   help="channels the spatial head also reduces the backbone's stride-16 map to, "
                   "beside the last map (default 0: none, or the --init model's); with --init, "
                   "a model without it gains it, keeping what it computes")  # fmt: skip
    t.add_argument("--loss", choices=options.LOSSES, help="training loss (default: the preset's)")
    t.add_argument("--dropout", type=non_negative_float, metavar="P",
                   help="the head's dropout probability, below 1 (default: the preset's, 0.2 "
                   "paper, 0 default); it has no weights, so a warm start may change "
                   "it")  # fmt: skip
    t.add_argument("--weight-decay", type=non_negative_float, metavar="W",
                   help="AdamW's decoupled weight decay on the weight matrices and kernels, "
                   "per unit learning rate (default 0: Adam)")  # fmt: skip
    t.add_argument("--epochs", type=positive_int, help="at most this many epochs (default 200)")
    t.add_argument("--batch-size", type=positive_int,
                   help="default: the preset's (32 paper, 64 default)")  # fmt: skip
    t.add_argument("--lr", type=positive_float,
                   help="initial learning rate (default: the preset's)")  # fmt: skip
    t.add_argument("--schedule", choices=options.SCHEDULES,
                   help="learning-rate schedule: plateau (× 0.8 after 3 epochs without a "
                   "better validation MAE) or cosine (from --lr down to 1e-8 along --epochs, "
                   "once per epoch) (default plateau)")  # fmt: skip
    t.add_argument("--seed", type=non_negative_int, help="seed of the first split (default 0)")
    t.add_argument("--device", type=device_spec, default="auto", help=DEVICE_HELP)
    t.add_argument("--amp", action=argparse.BooleanOptionalAction, default=None,
                   help="mixed precision: float16 on CUDA, bfloat16 on the CPU (default: on "
                   "CUDA only)")  # fmt: skip
    t.add_argument("--keep-ambiguous", action="store_true", default=None,
                   help="train on images without a decodable marker too")  # fmt: skip
    t.add_argument("--json", action="store_true",
                   help="print metrics.json, with the model directory as model_dir, instead "
                   "of the tables; progress goes to stderr")  # fmt: skip
    t.set_defaults(func=_train)

    e = sub.add_parser(
        "evaluate",
        help="the paper's metrics of a model on datasets (Table 1 / Table 2), with plots",
        description="Evaluate a model on datasets: on its training dataset, or another render "
        "of its poses, the saved model's held-out test images; on others, every usable image. "
        "Writes report.md (with the training curves of a model that has train_log.csv), "
        "metrics.json and plots.",
        epilog=examples(
            "evaluate models/B1 data/B1",
            "evaluate models/B1 data/B1 data/B_random --json",
            "evaluate analytic data/B_random --out out/analytic",
        ),
    )
    e.add_argument("model", type=Path,
                   help="model directory, or analytic (the scene's markers)")  # fmt: skip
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
    e.add_argument("--device", type=device_spec, default="auto", help=DEVICE_HELP)
    e.set_defaults(func=_evaluate)

    p = sub.add_parser(
        "predict",
        help="estimate the robot pose seen in camera images",
        description="Estimate the pose in each image: a tab-separated line per image (x, y "
        "in m, θ in degrees, the markers that decode in SimTwo's 640×480 frame of the view, "
        "whether it is ambiguous). An image that "
        "cannot be read, or not of the camera's aspect ratio, gets an error line (on stderr; "
        "with --json, a JSON line with error) naming it; the others are still estimated, and "
        "the exit status is then 1.",
        epilog=examples(
            "predict scenes/robotatfactory4/model frame.png",
            "predict models/B1 shots/*.png --json",
        ),
    )
    p.add_argument("model", type=Path, help="model directory")
    p.add_argument("images", type=Path, nargs="+", help="RGB images (PNG, JPEG)")
    p.add_argument("--json", action="store_true",
                   help="one JSON object per line: image, x, y, theta (rad), markers, "
                   "ambiguous; or image and error")  # fmt: skip
    p.add_argument("--device", type=device_spec, default="auto", help=DEVICE_HELP)
    p.set_defaults(func=_predict)

    x = sub.add_parser(
        "export",
        help="write the whole pose model as ONNX",
        epilog=examples("export models/B1 --onnx models/B1/pose.onnx"),
    )
    x.add_argument("model", type=Path, help="model directory")
    x.add_argument("--onnx", type=output_file(".onnx"), required=True,
                   help="ONNX file to write (.onnx)")  # fmt: skip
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
        epilog=examples(
            "compare data/B1 data/B_random --model models/B1 --out out/compare",
            "compare data/B1 --model models/B1 --out out/compare-route "
            "--route scenes/robotatfactory4/routes/tour.toml",
        ),
    )
    c.add_argument("dataset", type=Path, help="dataset directory (split into train and test)")
    c.add_argument("heldout", type=Path, nargs="*", help="off-grid datasets to test on too")
    c.add_argument("--model", type=Path, action="append", default=[], metavar="MODEL_DIR",
                   help="a CNN model directory to compare (repeatable; default: none)")  # fmt: skip
    c.add_argument("--out", type=Path, required=True, help="output directory")
    c.add_argument("--repeats", type=positive_int, default=3, help="random splits (default 3)")
    c.add_argument("--seed", type=non_negative_int, default=0,
                   help="seed of the first split (default 0)")  # fmt: skip
    c.add_argument("--trees", type=positive_int, default=100,
                   help="trees of the forest (default 100)")  # fmt: skip
    c.add_argument("--route", type=Path,
                   help="also drive this route (TOML) in the Python sim with each model and the "
                   "analytic baseline, behind the pose filter")  # fmt: skip
    c.add_argument("--robust-images", type=positive_int, default=300, metavar="N",
                   help="first-split test images to perturb, drawn at random "
                   "(default 300)")  # fmt: skip
    c.add_argument("--fuse-markers", action="store_true",
                   help="also score each --model fused with the analytic marker method, as "
                   "serve --fuse-markers answers")  # fmt: skip
    c.add_argument("--device", type=device_spec, default="auto", help=DEVICE_HELP)
    c.set_defaults(func=_compare, route_driver=route_driver)


def _train(args: argparse.Namespace) -> int:
    from estimator.evaluation.results import save_training
    from estimator.model.modeldir import ModelError
    from estimator.training import distributed
    from estimator.training.checkpoint import CHECKPOINT, CheckpointMismatch
    from estimator.training.config import weights_path
    from estimator.training.curves import TRAIN_LOG
    from estimator.training.request import requested_config
    from estimator.training.train import stopped_by_signals, train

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
        "schedule": args.schedule,
        "seed": args.seed,
        "keep_ambiguous": args.keep_ambiguous,
    }
    try:
        config = requested_config(args.preset, args.init, head=args.head, reduce=args.reduce,
                                  hidden=args.hidden, skip=args.skip, dropout=args.dropout,
                                  **overrides)  # fmt: skip
        weights_path(config)  # a backbone without packaged weights needs --weights
    except ModelError:
        raise  # the --init model cannot be read: a failure, not a usage error
    except ValueError as e:
        raise UsageError(str(e)) from e
    checkpoint = args.out / CHECKPOINT
    try:
        with stopped_by_signals():
            result = train(args.dataset, config, progress=not args.quiet, log=chatter(args),
                           curves=args.out / TRAIN_LOG, device=args.device, amp=args.amp,
                           checkpoint=checkpoint)  # fmt: skip
        writer = distributed.is_writer()  # (asked before the process group is left)
    except CheckpointMismatch as e:
        raise UsageError(f"{e.path} is the checkpoint of another training "
                         f"({'; '.join(e.differences)}): delete it to start this one afresh, "
                         "or pick another --out") from e  # fmt: skip
    finally:
        distributed.shutdown()
    if not writer:
        return EXIT_INTERRUPTED if result.interrupted else 0  # rank 0 writes and reports
    out = save_training(result, args.out, progress=not args.quiet)
    if not result.interrupted:  # kept after an interruption: the same command resumes
        checkpoint.unlink(missing_ok=True)
    if args.json:
        metrics = json.loads((out / "metrics.json").read_text())
        print(json.dumps({**metrics, "model_dir": str(out.resolve())}, indent=1))
    else:
        report = (out / "report.md").read_text(encoding="utf-8")
        print(report.split("## Error distribution")[0].rstrip())
        print(f"\nwrote {out}")
    if result.interrupted:
        print("interrupted: the model holds the best epoch before the interruption",
              file=sys.stderr)  # fmt: skip
        return EXIT_INTERRUPTED
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from estimator.evaluation.evaluate import evaluate, evaluation_text

    evals, content = evaluate(
        args.model, args.datasets, args.out, keep_ambiguous=args.keep_ambiguous,
        progress=not args.quiet, part=args.part, fuse_markers=args.fuse_markers,
        device=args.device,
    )  # fmt: skip
    print(json.dumps(content, indent=1) if args.json else evaluation_text(evals, content))
    return 0


def _predict(args: argparse.Namespace) -> int:
    import math

    from estimator.data.dataset import DatasetError
    from estimator.data.images import load_image
    from estimator.model.inference import PoseEstimator

    estimator = PoseEstimator.load(args.model, device=args.device)
    if not args.json:
        print("image\tx_m\ty_m\ttheta_deg\tmarkers\tambiguous")
    failed = 0
    for path in args.images:
        try:
            est = estimator.predict(load_image(path))
        except (DatasetError, ValueError) as e:  # this image only: the others still are
            failed += 1
            error = str(e) if isinstance(e, DatasetError) else f"{path}: {e}"
            if args.json:
                print(json.dumps({"image": str(path), "error": error}), flush=True)
            else:
                print(f"simtwo-bridge predict: error: {error}", file=sys.stderr, flush=True)
            continue
        if args.json:
            print(json.dumps({"image": str(path), "x": est.x, "y": est.y, "theta": est.theta,
                              "markers": est.markers, "ambiguous": est.ambiguous}),
                  flush=True)  # fmt: skip
        else:
            print(f"{path}\t{est.x:.4f}\t{est.y:.4f}\t{math.degrees(est.theta):.2f}\t"
                  f"{est.markers}\t{int(est.ambiguous)}", flush=True)  # fmt: skip
    return EXIT_FAILURE if failed else 0


def _export(args: argparse.Namespace) -> int:
    from estimator.model.export import export_onnx

    export_onnx(args.model, args.onnx)
    print(f"wrote {args.onnx}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from estimator.evaluation.compare import compare

    compare(args.dataset, args.heldout, args.model, args.out, repeats=args.repeats,
            seed=args.seed, trees=args.trees, route=args.route, route_driver=args.route_driver,
            robust_images=args.robust_images, fuse_markers=args.fuse_markers,
            progress=not args.quiet, device=args.device)  # fmt: skip
    text = (args.out / "comparison.md").read_text(encoding="utf-8")
    print(text.split("\n## ")[0].rstrip())
    print(f"\nwrote {args.out}/comparison.md, comparison.json, robustness.png")
    return 0
