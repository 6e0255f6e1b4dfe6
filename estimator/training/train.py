"""Training the pose heads on cached trunk features, with the paper's protocol.

The protocol (paper §3.3): split the usable images 80/10/10 into train, validation and test;
train with Adam, reducing the learning rate on a plateau of the validation MAE and stopping
early when it no longer improves; measure on the test part; repeat with new random splits and
report mean ± std. The model of the first repetition is the one saved.

It runs on any device (`device.resolve_device`), with mixed precision on CUDA, resumes
from its checkpoint after an interruption (`checkpoint`), and under torchrun splits each
batch over the ranks (`distributed`).
"""

from __future__ import annotations

import contextlib
import copy
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import numpy as np
import torch

from estimator.data.dataset import Dataset, open_dataset
from estimator.device import describe_device, mixed_precision
from estimator.files import file_sha256
from estimator.metrics import PoseMetrics, pose_metrics
from estimator.model.backbones import build_backbone
from estimator.model.features import TrunkKey, trunk_features
from estimator.model.heads import TargetCoding
from estimator.model.network import PoseHeads, Tail, Trunk, frozen
from estimator.training import distributed
from estimator.training.checkpoint import (
    fingerprint,
    fit_from_record,
    fit_record,
    read_checkpoint,
    resumed_at,
    write_checkpoint,
)
from estimator.training.config import TrainConfig, weights_path
from estimator.training.curves import TrainLog
from estimator.training.epochs import (
    FitResult,
    _cpu,
    device_pool,
    fit,
    predict_features,
    set_trainable,
)
from estimator.training.splits import split_around, split_indices
from estimator.training.warm_start import held_out, warm_heads

__all__ = ["Repetition", "TrainResult", "fresh_heads", "stopped_by_signals", "train"]


@dataclass
class Repetition:
    """One repetition of the protocol: its split, models, and test metrics."""

    seed: int
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray
    heads: PoseHeads
    fits: list[FitResult]
    metrics: PoseMetrics
    test_pred: np.ndarray


@dataclass
class TrainResult:
    """A finished training: the data used, the repetitions, the trunk and its key."""

    config: TrainConfig
    dataset: Dataset
    files: list[str]
    poses: np.ndarray
    trunk: Trunk
    key: TrunkKey
    repetitions: list[Repetition]
    interrupted: bool = False  # Ctrl-C stopped it: fewer repetitions or epochs than asked for
    curves: list[dict] = field(default_factory=list)  # every epoch's row (`curves.TrainLog`)
    resumed_epochs: int = 0  # epochs (of all repetitions) taken from the checkpoint, not run


def train(
    dataset: str | Path | Dataset,
    config: TrainConfig,
    *,
    progress: bool = True,
    log: Callable[[str], None] = print,
    curves: str | Path | None = None,
    device: str | torch.device = "auto",
    amp: bool | None = None,
    checkpoint: str | Path | None = None,
) -> TrainResult:
    """Run the protocol on a dataset directory; nothing is written but the feature cache,
    when `curves` names a file (a model directory's `curves.TRAIN_LOG`) each epoch's row of
    the training curves, appended as it ends, and when `checkpoint` names a file, the
    checkpoint after each epoch.

    `device` is where the trunk and the epochs run (`device.resolve_device`: a RuntimeError
    before any work when it is not there); `amp` as for `device.mixed_precision` (None:
    float16 on CUDA, none on the CPU; True on the CPU: bfloat16).

    With `checkpoint`, a file there of the same training (`checkpoint.fingerprint`: the
    configuration, the usable images and poses, the trunk; not the device) is resumed from:
    the repetitions it finished are restored, and the one it was in goes on after its last
    epoch exactly as it would have (the log says "resuming at epoch N"); the curves drop
    their rows after that epoch. A file of another training is refused with
    `checkpoint.CheckpointMismatch` (a ValueError naming the file and what differs). The
    file is left: the caller deletes it once the result is kept.

    Under torchrun (`distributed`), each rank trains on its share of every batch and only
    rank 0 logs, shows progress and writes the cache, curves and checkpoint.

    Poses are (x m, y m, θ rad) in SimTwo's world frame; see `results.save_training` to keep
    the result.
    """
    ranks = distributed.setup(device)
    dev = ranks.device
    dtype = mixed_precision(dev, amp)
    if not ranks.writer:
        progress, log = False, _silent
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    rows = ds.training_rows(config.keep_ambiguous)
    if len(rows) < 10:
        raise ValueError(f"{ds.folder}: {len(rows)} usable images; at least 10 are needed")
    files = [r.file for r in rows]
    poses = np.array([(r.x, r.y, r.theta) for r in rows], dtype=np.float64)
    wpath = weights_path(config)
    backbone = build_backbone(config.backbone, wpath)
    trunk = frozen(Trunk(backbone, config.cut_blocks))
    size = config.input_size or ds.info.size
    key = TrunkKey(config.backbone, file_sha256(wpath), tuple(size), config.cut_blocks)
    mark = fingerprint(config, files, poses, key)
    saved = read_checkpoint(checkpoint, mark) if checkpoint is not None else None
    where = describe_device(dev)
    if dtype is not None:
        where += f", mixed precision {str(dtype).removeprefix('torch.')}"
    if ranks.world > 1:
        where += f", {ranks.world} processes"
    log(f"{ds.folder}: {len(rows)} images; features of {config.backbone}; on {where}")
    if saved is not None:
        r, g, e = resumed_at(saved)
        log(f"{checkpoint}: resuming at epoch {e} of repetition {r}/{config.repeats}"
            + (f", model {g}" if not config.joint else ""))  # fmt: skip
    with distributed.writer_first():  # rank 0 computes what is not cached; the others read it
        pool = _pool(ds, files, trunk, key, config, progress, log, dev, amp)  # row i + c·n: copy c
        # With skip the trunk ends at the stride-16 map, in front of frozen blocks of the
        # tail: their output is cached too (the trunk cut in front of the trained blocks
        # gives it), so no epoch runs them.
        tail_pool = None
        if config.cut_blocks > config.tail_blocks:
            log(f"features in front of the {config.tail_blocks} trained blocks")
            tail_pool = _pool(ds, files, frozen(Trunk(backbone, config.tail_blocks)),
                              replace(key, tail_blocks=config.tail_blocks), config, progress,
                              log, dev, amp)  # fmt: skip
    feats = pool[: len(files)]
    shape = tuple(feats.shape[1:])
    on_dev = device_pool(pool, dev)  # what the epochs read: on a GPU whole when it fits
    tail_on_dev = None if tail_pool is None else device_pool(tail_pool, dev)
    pool_poses = np.tile(poses, (config.augment + 1, 1))
    held = held_out(config.init, ds, files, log) if config.init is not None else None
    epochs = TrainLog(Path(curves) if curves is not None and ranks.writer else None,
                      saved["curves"] if saved is not None else None)  # fmt: skip
    done = saved["repetitions"] if saved is not None else []
    current = saved["current"] if saved is not None else None
    reps, records, stopped = [], [], False
    for r in range(config.repeats):
        seed = config.seed + r
        if held is None:
            tr, va, te = split_indices(len(rows), config.split, seed)
        else:
            tr, va, te = split_around(held, config.split, seed)
        torch.manual_seed(seed)
        if config.init is not None:
            # its coding too: the weights are fitted to it
            heads = warm_heads(config, key, backbone, shape)
        else:
            heads = fresh_heads(config, backbone, shape, poses[tr, :2])
        if tail_pool is not None:
            _check_frozen_front(heads.tail, backbone, config.tail_blocks)
        fits: list[FitResult] = []
        resume = None
        if r < len(done):  # finished before the interruption
            heads.load_state_dict(done[r]["heads"])
            fits = [fit_from_record(f) for f in done[r]["fits"]]
        elif current is not None and current["repetition"] == r:
            heads.load_state_dict(current["heads"])
            fits = [fit_from_record(f) for f in current["fits"]]
            resume = current["fit"]
        groups = [config.targets] if config.joint else [(t,) for t in config.targets]
        for g, group in enumerate(groups):
            if g < len(fits):
                continue
            desc = f"repeat {r + 1}/{config.repeats} {'+'.join(group)}"
            tr_pool = np.concatenate([tr + c * len(files) for c in range(config.augment + 1)])
            stage = partial(epochs.epoch, r + 1, "+".join(group))
            save = None
            if checkpoint is not None and ranks.writer:
                save = partial(_save, Path(checkpoint), mark, records, r, g, heads, fits, epochs)
            fits.append(fit(heads, group, on_dev, pool_poses, tr_pool, va, config, desc,
                            progress, seed, tail_on_dev, on_epoch=stage, device=dev, amp=amp,
                            resume=resume, on_checkpoint=save))  # fmt: skip
            resume = None
            if fits[-1].interrupted:
                break
        stopped = fits[-1].interrupted
        if stopped and len(fits) < len(groups):  # a target never trained: no model to keep
            if not reps:
                raise KeyboardInterrupt
            log(f"interrupted: repetition {r + 1} left out, {len(reps)} kept")
            break
        pred = predict_features(heads, feats[te])
        m = pose_metrics(poses[te], pred)
        log(
            f"repeat {r + 1}/{config.repeats}: test MAE x {m.x.mae * 1000:.1f} mm, "
            f"y {m.y.mae * 1000:.1f} mm, θ {m.theta.mae:.2f}°"
            + "".join(f"; {'+'.join(f.targets)} {f.epochs} epochs {f.seconds:.0f} s" for f in fits)
        )
        reps.append(Repetition(seed, tr, va, te, heads, fits, m, pred))
        if stopped:
            f = fits[-1]
            log(f"interrupted after {f.epochs} epochs: kept epoch {f.best_epoch}, the best so "
                f"far, and {len(reps)} of {config.repeats} repetitions")  # fmt: skip
            break
        records.append({"heads": _cpu(heads.state_dict()), "fits": [fit_record(f) for f in fits]})
    resumed = len(saved["curves"]) if saved is not None else 0
    return TrainResult(config, ds, files, poses, trunk, key, reps, stopped, epochs.rows, resumed)


def _save(
    path: Path,
    mark: dict,
    records: list[dict],
    repetition: int,
    group: int,
    heads: PoseHeads,
    fits: list[FitResult],
    curves: TrainLog,
    state: dict,
) -> None:
    """Write the checkpoint after an epoch of `heads`' fit of target group `group`:
    `state` as `epochs.fit` gives it, beside the finished repetitions' `records`, the group's
    `fits` before it and the `curves` so far (`checkpoint`'s layout)."""
    current = {"repetition": repetition, "group": group, "heads": _cpu(heads.state_dict()),
               "fits": [fit_record(f) for f in fits], "fit": state}  # fmt: skip
    write_checkpoint(path, {"fingerprint": mark, "repetitions": records, "current": current,
                            "curves": curves.rows})  # fmt: skip


def _silent(_: str) -> None:
    """The log of a rank other than 0."""


@contextlib.contextmanager
def stopped_by_signals() -> Iterator[None]:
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


def _pool(
    ds: Dataset,
    files: list[str],
    trunk: Trunk,
    key: TrunkKey,
    config: TrainConfig,
    progress: bool,
    log: Callable[[str], None],
    device: torch.device,
    amp: bool | None,
) -> torch.Tensor:
    """The trunk's cached features of `files`, then of each perturbed copy of them
    (`config.augment`), as one float16 tensor in memory: row i + c·n is image i's copy c.
    Missing ones are computed on `device` with `amp` (`features.trunk_features`)."""
    run = partial(trunk_features, progress=progress, device=device, amp=amp)
    parts = [np.array(run(ds, files, trunk, key))]
    for c in range(config.augment):
        log(f"features of perturbed copy {c + 1}/{config.augment}")
        parts.append(np.array(run(ds, files, trunk, replace(key, augment=(config.seed, c)))))
    return torch.from_numpy(np.concatenate(parts) if len(parts) > 1 else parts[0])


def fresh_heads(
    config: TrainConfig, backbone: torch.nn.Module, trunk_shape: tuple[int, ...], xy: np.ndarray
) -> PoseHeads:
    """A randomly initialised tail (a copy of the backbone's end) and heads; `xy` (N, 2) m are
    the training part's positions, for the standardised coding."""
    k = config.cut_blocks
    tail = Tail(copy.deepcopy(backbone) if k else None, k)
    feature_shape = _tail_output_shape(tail, trunk_shape)
    coding = config.coding
    if config.standardize:
        coding = TargetCoding.standardized(xy, config.coding.angle)
    skip_shape = tuple(trunk_shape) if config.head.skip else None
    heads = PoseHeads(tail, config.head, coding, config.targets, feature_shape, config.joint,
                      skip_shape)  # fmt: skip
    set_trainable(heads, config.tail_blocks)  # the copy of the frozen backbone had them off
    return heads


def _tail_output_shape(tail: Tail, trunk_shape: tuple[int, ...]) -> tuple[int, int, int]:
    with torch.inference_mode():
        c, h, w = tail(torch.zeros(1, *trunk_shape)).shape[1:]
    return int(c), int(h), int(w)


def _check_frozen_front(tail: Tail, backbone: torch.nn.Module, trained: int) -> None:
    """The tail's frozen blocks (those in front of its last `trained`) must be the backbone's
    own, or the cached features in front of the trained blocks would not be their output.
    `warm_start.init_config` ensures it: a warm start never trains fewer blocks than its model
    did."""
    n = len(backbone._blocks)
    front = list(tail.blocks)[: tail.tail_blocks - trained]
    pairs = list(zip(front, backbone._blocks[n - tail.tail_blocks : n - trained], strict=True))
    if not trained:
        pairs += [(tail.conv_head, backbone._conv_head), (tail.bn, backbone._bn1)]
    for mine, theirs in pairs:
        other = theirs.state_dict()
        if any(not torch.equal(t, other[k]) for k, t in mine.state_dict().items()):
            raise AssertionError("a frozen block of the tail is not the backbone's")
