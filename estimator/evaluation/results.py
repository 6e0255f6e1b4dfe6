"""Keeping a training: the model directory, its report, metrics and plots."""

from __future__ import annotations

import json
import platform
from pathlib import Path
from typing import Any

import numpy as np
import torch

import estimator.evaluation.report as report
from estimator.data.dataset import MANIFEST
from estimator.data.images import load_image
from estimator.files import file_sha256
from estimator.metrics import summarize
from estimator.model.inference import PoseEstimator, time_inference
from estimator.model.modeldir import (
    MODEL_JSON,
    WEIGHTS,
    LoadedModel,
    ModelInfo,
    network_info,
    save_model,
    write_model_info,
    write_split,
)
from estimator.model.network import PoseHeads, PoseModel, Tail
from estimator.training.curves import TRAIN_LOG, write_train_log
from estimator.training.train import TrainResult

TIMED_IMAGES = 20


def final_model(result: TrainResult) -> PoseModel:
    """The first repetition's model as one network (trunk, trained tail, heads)."""
    rep = result.repetitions[0]
    backbone = result.trunk.backbone
    heads = rep.heads
    k = heads.tail.tail_blocks  # the trained blocks, and with skip the frozen ones before them
    if k:
        # Put the trained tail back into the backbone, so the saved network has one copy of
        # every layer: the trunk runs the front, the tail the (now trained) end.
        n = len(backbone._blocks)
        for i, block in enumerate(heads.tail.blocks):
            backbone._blocks[n - k + i].load_state_dict(block.state_dict())
        backbone._conv_head.load_state_dict(heads.tail.conv_head.state_dict())
        backbone._bn1.load_state_dict(heads.tail.bn.state_dict())
        shared = PoseHeads(
            Tail(backbone, k), result.config.head, heads.coding, heads.targets,
            heads.feature_shape, heads.joint, heads.skip_shape,
        )  # fmt: skip
        shared.heads.load_state_dict(heads.heads.state_dict())
        heads = shared
    # On the CPU, so that the model directory loads on any device.
    return PoseModel(result.config.backbone, result.trunk, heads).cpu().eval()


def save_training(result: TrainResult, out: str | Path, *, progress: bool = True) -> Path:
    """Write the model directory `out`: weights.pt, model.json, split.json (the saved model's
    test and validation images), metrics.json, train_log.csv (the curves of every epoch run,
    as `train` appends them), report.md and plots. Returns `out`."""
    out = Path(out)
    cfg = result.config
    ds = result.dataset
    model = final_model(result)
    summary = summarize([r.metrics for r in result.repetitions])
    h = model.heads
    net = network_info(
        cfg.backbone, result.key.input_size, cfg.cut_blocks, cfg.head, h.coding, h.targets,
        h.joint, h.feature_shape, h.skip_shape,
    )  # fmt: skip
    info: dict[str, Any] = {
        "network": net,
        "trunk_key": result.key.to_dict(),
        "dataset": _dataset_info(result),
        "training": _training_info(result),
        "metrics": summary.to_dict(),
        "versions": _versions(),
    }
    save_model(out, model, info)
    rep = result.repetitions[0]
    write_split(out, [result.files[i] for i in rep.test], [result.files[i] for i in rep.val])
    estimator = PoseEstimator(LoadedModel(out, model, ModelInfo.from_dict(info, out / MODEL_JSON)))
    images = [load_image(ds.folder / result.files[i]) for i in rep.test[:TIMED_IMAGES]]
    timing = time_inference(estimator, images)
    size_mb = (out / WEIGHTS).stat().st_size / 1e6
    info["inference"] = {**timing, "images": len(images), "model_mb": size_mb}
    write_model_info(out, info)  # now with the timings and the size of the saved weights
    extra = _extra_rows(result, timing, size_mb)
    write_train_log(out / TRAIN_LOG, result.curves)  # whole, as `train(curves=...)` streams it
    name = ds.folder.name
    (out / "metrics.json").write_text(
        json.dumps(
            report.metrics_json({name: summary}, {"inference": info["inference"]}),
            indent=1,
            allow_nan=False,
        )
        + "\n"
    )
    report.write_report(
        out,
        f"{cfg.preset} preset on {name}",
        {name: summary},
        _runs_info(result),
        result.poses[rep.test],
        rep.test_pred,
        extra_rows={k: {name: v} for k, v in extra.items()},
        training=result.curves,
    )
    return out


def _dataset_info(result: TrainResult) -> dict:
    ds = result.dataset
    return {
        "path": str(ds.folder.resolve()),
        "manifest_sha256": file_sha256(ds.folder / MANIFEST),
        "scene_hash": ds.info.scene_hash,
        "image": ds.info.raw.get("image"),
        "camera": ds.info.camera,
        "attitude": ds.info.attitude,  # how the robot stood in the renders
        "supersample": ds.info.supersample,  # samples per pixel along each axis
        "sampling": ds.info.sampling,  # what its file names stand for (see warm_start.held_out)
        "images_used": len(result.files),
        "keep_ambiguous": result.config.keep_ambiguous,
    }


def _training_info(result: TrainResult) -> dict:
    return {
        "config": result.config.to_dict(),
        "interrupted": result.interrupted,
        "repetitions": [
            {
                "seed": r.seed,
                "train": len(r.train),
                "val": len(r.val),
                "test": len(r.test),
                "models": [
                    {
                        "targets": list(f.targets),
                        "epochs": f.epochs,
                        "best_epoch": f.best_epoch,
                        "seconds": round(f.seconds, 2),
                        "history": f.history,
                        "interrupted": f.interrupted,
                    }
                    for f in r.fits
                ],
            }
            for r in result.repetitions
        ],
    }


def _extra_rows(result: TrainResult, timing: dict, size_mb: float) -> dict:
    rows: dict[str, Any] = {"Quantity of images": len(result.files)}
    models: dict[str, list[float]] = {}
    for r in result.repetitions:
        for f in r.fits:
            models.setdefault("+".join(f.targets), []).append(f.seconds)
    for name, secs in models.items():
        std = float(np.std(secs, ddof=1)) if len(secs) > 1 else 0.0
        rows[f"Training time ({name}) [s]"] = (float(np.mean(secs)), std)
    rows["Inference, network [ms]"] = timing["network_ms"]
    rows["Inference, with preprocessing [ms]"] = timing["pose_ms"]
    rows["Marker count [ms]"] = timing["markers_ms"]
    rows["Model size [MB]"] = size_mb
    return rows


def _runs_info(result: TrainResult) -> dict:
    cfg = result.config
    return {
        "dataset": str(result.dataset.folder),
        "preset": cfg.preset,
        "backbone": cfg.backbone,
        "head": cfg.head.kind + (f", stride-16 map to {cfg.head.skip}" if cfg.head.skip else ""),
        "fine-tuned blocks": cfg.tail_blocks,
        "repetitions": len(result.repetitions),
        "seeds": [r.seed for r in result.repetitions],
        "split (train/val/test)": [
            f"{len(r.train)}/{len(r.val)}/{len(r.test)}" for r in result.repetitions
        ],
        "torch threads": torch.get_num_threads(),
        "machine": f"{platform.machine()}, {platform.processor() or 'cpu'}",
    }


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("simtwo-bridge")
    except PackageNotFoundError:
        ours = None
    return {"simtwo-bridge": ours, "torch": torch.__version__, "python": platform.python_version()}
