"""Head, loss and training variants of the default preset on one dataset, same features.

Usage: python benchmarks/bench_heads.py DATASET [--variants NAME ...] [--repeats N]
                                        [--epochs N] [--heldout DATASET]

Each variant is the default configuration with a few fields changed (VARIANTS below); all
read the same cached backbone features. Prints one Markdown row per variant: test MAE of x,
y, θ (mean over repetitions), median and 95th percentile of the position error, share of
gross errors, epochs and training seconds; with --heldout, also the first repetition's model
on that dataset (e.g. off-grid random poses).
"""

from __future__ import annotations

import argparse
import datetime
import platform
from dataclasses import replace

import numpy as np
import torch

from estimator.data.dataset import open_dataset
from estimator.metrics import pose_metrics, summarize
from estimator.model.features import trunk_features
from estimator.model.heads import HeadSpec, TargetCoding
from estimator.training.config import PRESET_CONFIGS, TrainConfig
from estimator.training.epochs import predict_features
from estimator.training.train import train

BASE = PRESET_CONFIGS["default"]
VARIANTS: dict[str, dict] = {
    "default": {},
    "mse": {"loss": "mse"},
    "cm-huber": {
        "loss": "huber", "standardize": False, "coding": TargetCoding(position_scale=(100, 100))
    },
    "dropout0.2": {"head": HeadSpec(dropout=0.2)},
    "wide": {"head": HeadSpec(reduce=128, hidden=512)},
    "xwide": {"head": HeadSpec(reduce=128, hidden=1024)},
    "lr3e-4": {"lr": 3e-4},
    "pooled": {"head": HeadSpec(kind="pooled", hidden=512)},
    "batch256": {"batch_size": 256, "lr": 2e-3},
    "finetune1": {"tail_blocks": 1},
    "finetune2": {"tail_blocks": 2},
}  # fmt: skip


def _config(name: str, repeats: int, epochs: int | None) -> TrainConfig:
    cfg = replace(BASE, repeats=repeats, **VARIANTS[name])
    return replace(cfg, max_epochs=epochs) if epochs else cfg


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--heldout", default=None, help="a second dataset to test the models on")
    args = ap.parse_args()
    held = open_dataset(args.heldout) if args.heldout else None
    print(
        f"{datetime.date.today()}, {platform.machine()}, {torch.get_num_threads()} torch "
        f"threads; {args.dataset}, {args.repeats} repetition(s)\n"
    )
    print(
        "| variant | MAE x [mm] | MAE y [mm] | MAE θ [°] | median / p95 pos. [mm] | gross [%] "
        "| epochs | train [s] | held-out MAE x, y [mm], θ [°] |"
    )
    print("|---|--:|--:|--:|--:|--:|--:|--:|--:|")
    for name in args.variants:
        result = train(args.dataset, _config(name, args.repeats, args.epochs), log=lambda _: None)
        s = summarize([r.metrics for r in result.repetitions])
        fits = [f for r in result.repetitions for f in r.fits]
        cell = ""
        if held is not None:
            rows = held.training_rows()
            feats = trunk_features(held, [r.file for r in rows], result.trunk, result.key)
            pred = predict_features(result.repetitions[0].heads, feats)
            m = pose_metrics(np.array([(r.x, r.y, r.theta) for r in rows]), pred)
            cell = f"{m.x.mae * 1e3:.1f}, {m.y.mae * 1e3:.1f}, {m.theta.mae:.2f}"
        print(
            f"| {name} | {s.mean['x.mae'] * 1e3:.2f} | {s.mean['y.mae'] * 1e3:.2f} "
            f"| {s.mean['theta.mae']:.2f} | {s.mean['p50_pos_m'] * 1e3:.1f} / "
            f"{s.mean['p95_pos_m'] * 1e3:.1f} | {s.mean['gross_frac'] * 100:.2f} "
            f"| {np.mean([f.epochs for f in fits]):.0f} | {np.mean([f.seconds for f in fits]):.0f} "
            f"| {cell} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
