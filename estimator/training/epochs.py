"""The epoch loop: training a model's tail and heads on cached trunk features with Adam,
a learning rate reduced on a plateau of the validation MAE (or along a cosine) and early
stopping, on any device and under torchrun; and the poses a model gives for cached
features."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from estimator.device import autocast, grad_scaler, mixed_precision, resolve_device
from estimator.metrics import heading_errors
from estimator.model.heads import TargetCoding
from estimator.model.network import PoseHeads
from estimator.training import distributed
from estimator.training.config import TrainConfig

VAL_BATCH = 512  # validation images per pass of the heads


@dataclass
class FitResult:
    """One model's training: epochs run, seconds, and the per-epoch history; interrupted when
    Ctrl-C stopped it after `epochs` whole epochs (the best of those is kept)."""

    targets: tuple[str, ...]
    epochs: int
    best_epoch: int
    seconds: float
    history: list[dict] = field(default_factory=list)
    interrupted: bool = False


def set_trainable(heads: PoseHeads, trained: int) -> None:
    """Gradients on for the heads and the tail's last `trained` blocks (and its head conv
    when any train); off for the tail's blocks in front of them."""
    for p in heads.parameters():
        p.requires_grad_(True)
    tail = heads.tail
    if tail.tail_blocks > trained:
        still = list(tail.blocks)[: tail.tail_blocks - trained]
        if not trained:
            still += [tail.conv_head, tail.bn]
        for p in (p for m in still for p in m.parameters()):
            p.requires_grad_(False)


# Residuals enter the loss in units of what the estimate is for: 3 mm of position weigh as
# much as 1° of heading (the accuracy goals: 5 mm and 1° on the whole field, 1.5 mm and 0.5°
# on the small square). Coding positions by their spread keeps the outputs well conditioned;
# this keeps the balance between targets independent of that spread.
LOSS_UNIT_M = 0.003
LOSS_UNIT_DEG = 1.0


def _loss(
    config: TrainConfig,
    coding: TargetCoding,
    target: str,
    out: torch.Tensor,
    goal: torch.Tensor,
) -> torch.Tensor:
    residual = out - goal
    if target == "position":
        residual = residual / residual.new_tensor(coding.position_scale) / LOSS_UNIT_M
    elif coding.angle == "circle":
        residual = residual * (180.0 / math.pi) / LOSS_UNIT_DEG  # chord ≈ arc for small errors
    else:
        residual = residual / LOSS_UNIT_DEG
    if config.loss == "mse":
        return residual.pow(2).mean()
    if config.loss == "l1":
        return residual.abs().mean()
    return torch.nn.functional.huber_loss(residual, torch.zeros_like(residual), delta=1.0)


def optimizer(params: list[torch.nn.Parameter], config: TrainConfig) -> torch.optim.Optimizer:
    """Adam at `config.lr`; with `config.weight_decay`, AdamW decaying only the weight
    matrices and convolution kernels (the usual practice: biases and batch-norm scales are
    few, and shrinking them restrains no capacity)."""
    if not config.weight_decay:
        return torch.optim.Adam(params, lr=config.lr)
    groups = [
        {"params": [p for p in params if p.ndim > 1], "weight_decay": config.weight_decay},
        {"params": [p for p in params if p.ndim <= 1], "weight_decay": 0.0},
    ]
    return torch.optim.AdamW(groups, lr=config.lr)


def fit(
    heads: PoseHeads,
    targets: tuple[str, ...],
    feats: torch.Tensor,
    poses: np.ndarray,
    train_idx: np.ndarray,
    val_idx: np.ndarray,
    config: TrainConfig,
    desc: str = "train",
    progress: bool = True,
    seed: int = 0,
    tail_feats: torch.Tensor | None = None,
    on_epoch: Callable[[dict], None] | None = None,
    *,
    device: str | torch.device = "auto",
    amp: bool | None = None,
    resume: dict | None = None,
    on_checkpoint: Callable[[dict], None] | None = None,
) -> FitResult:
    """Train the tail and the heads of `targets` in place; the best validation epoch is kept,
    also when Ctrl-C stops the training after at least one whole epoch.

    `tail_feats`, rows as `feats`: the input of the tail's `config.tail_blocks` trained
    blocks, where its blocks in front of them are frozen (a head with skip); they then
    never run. The monitor is the validation MAE in mm for position and in degrees (on the
    circle) for orientation, summed when training both at once.

    `on_epoch` is called after each epoch with its curves: epoch, train_loss (the epoch's
    mean loss), val_loss (the same loss on the validation images), val_mae_x_mm,
    val_mae_y_mm, val_mae_theta_deg (None for a target not trained here) and lr (the rate
    for the next epoch).

    The epochs run on `device` (`device.resolve_device`) with `amp` as for
    `device.mixed_precision`; `feats` and `tail_feats` may be on it already (`device_pool`),
    else each batch is copied there. The heads are back on their own device afterwards.
    Under torchrun (`distributed`) each rank trains on its share of every batch.

    `on_checkpoint`, after each epoch, gets what `resume` takes to go on from there exactly
    (plain data and CPU tensors, see `checkpoint`): the epochs done, whether this fit is
    finished, the optimizer's, schedule's and random generators' states, the best epoch's
    state and the history; the weights are the heads' own.
    """
    start = time.perf_counter()
    dev = resolve_device(device)
    dtype = mixed_precision(dev, amp)
    rank, world = distributed.current()
    home = next(heads.parameters()).device
    only = None if heads.joint else targets[0]
    names = ["joint"] if heads.joint else list(targets)
    heads.to(dev)
    synced = world > 1 and dev.type == "cuda"  # SyncBatchNorm needs a GPU (not gloo on the CPU)
    if synced:
        for n in names:
            heads.heads[n] = torch.nn.SyncBatchNorm.convert_sync_batchnorm(heads.heads[n])
    modules = [heads.tail] + [heads.heads[n] for n in names]
    opt = optimizer([p for m in modules for p in m.parameters() if p.requires_grad], config)
    sched = schedule(opt, config)
    scaler = grad_scaler(dev, dtype)
    step = _Trained(heads, modules, only)
    if world > 1:
        step = DistributedDataParallel(step, device_ids=[dev.index] if dev.type == "cuda" else None)
    poses_t = torch.from_numpy(poses).float()
    goals = {t: heads.coding.encode(t, poses_t).to(dev) for t in targets}
    gen = torch.Generator().manual_seed(seed)
    val_feats = feats[torch.from_numpy(val_idx).to(feats.device)]  # gathered once, read every epoch
    k = config.tail_blocks
    val_tail = None
    if tail_feats is not None:
        val_tail = (k, tail_feats[torch.from_numpy(val_idx).to(tail_feats.device)])
    best, best_state, best_epoch, history = math.inf, None, 0, []
    first, finished, spent = 0, False, 0.0
    if resume is not None:
        opt.load_state_dict(resume["optimizer"])
        sched.load_state_dict(resume["scheduler"])
        if resume["scaler"]:  # (empty: a float32 or bfloat16 run's, which had none)
            scaler.load_state_dict(resume["scaler"])
        gen.set_state(resume["generator"])
        _set_rng(resume["rng"], dev)
        best, best_epoch, history = resume["best"], resume["best_epoch"], list(resume["history"])
        best_state = resume["best_state"]
        first, finished, spent = resume["epochs"], resume["finished"], resume["seconds"]
    epochs = range(first, first if finished else config.max_epochs)
    bar = tqdm(epochs, desc=desc, unit="epoch", disable=not progress, leave=False,
               initial=first, total=config.max_epochs)  # fmt: skip
    interrupted = False
    try:
        for epoch in bar:
            for m in modules:
                m.train()
            heads.tail.eval()  # fine-tuned blocks keep their ImageNet batch-norm statistics
            order = torch.from_numpy(train_idx)[torch.randperm(len(train_idx), generator=gen)]
            total = torch.zeros(2, dtype=torch.float64, device=dev)  # loss × rows, rows
            for i in range(0, len(order), config.batch_size):
                idx = order[i : i + config.batch_size]
                if len(idx) < 2 and i:
                    continue  # a batch of one cannot go through the heads' batch norm
                if len(idx) < world:
                    continue  # a rank would get no rows (only a last batch can be so small)
                mine = distributed.share(idx)
                ahead = None if tail_feats is None else (k, _rows(tail_feats, mine, dev))
                with autocast(dev, dtype):
                    out = step(_rows(feats, mine, dev), ahead)
                    loss = sum(_loss(config, heads.coding, t, out[t], goals[t][mine.to(dev)])
                               for t in targets)  # fmt: skip
                # DDP averages the ranks' gradients: weighing each rank's mean by its share
                # of the batch makes that the batch's mean, as in one process.
                weight = len(mine) * world / len(idx)
                opt.zero_grad(set_to_none=True)
                scaler.scale(loss * weight if world > 1 else loss).backward()
                scaler.step(opt)
                scaler.update()
                total += torch.stack([loss.detach().double() * len(mine),
                                      total.new_tensor(float(len(mine)))])  # fmt: skip
            loss_sum, count = distributed.summed(total.tolist(), dev)
            val = None
            if rank == 0:
                val = _validate(heads, config, targets, only, val_feats, poses[val_idx],
                                {t: g[val_idx] for t, g in goals.items()}, val_tail,
                                VAL_BATCH, dtype)  # fmt: skip
            val = dict(distributed.from_writer(val))  # every rank decides as rank 0
            monitor = val.pop("monitor")
            if config.schedule == "cosine":
                sched.step()
            else:
                sched.step(monitor)
            loss_mean, lr = loss_sum / max(count, 1), opt.param_groups[0]["lr"]
            history.append({"epoch": epoch + 1, "loss": loss_mean, "val_mae": monitor, "lr": lr})
            if on_epoch is not None:
                on_epoch({"epoch": epoch + 1, "train_loss": loss_mean, **val, "lr": lr})
            bar.set_postfix(val_mae=f"{monitor:.2f}")
            stop = False
            if monitor < best:  # the state first: an interruption between the two keeps a pair
                best_state = copy.deepcopy([_cpu(m.state_dict()) for m in modules])
                best, best_epoch = monitor, epoch + 1
            else:
                stop = epoch + 1 - best_epoch >= config.early_stop
            if on_checkpoint is not None:
                on_checkpoint({
                    "epochs": epoch + 1,
                    "finished": stop or epoch + 1 == config.max_epochs,
                    "optimizer": _cpu(opt.state_dict()),
                    "scheduler": sched.state_dict(),
                    "scaler": scaler.state_dict(),
                    "generator": gen.get_state(),
                    "rng": _rng(dev),
                    "best": best,
                    "best_epoch": best_epoch,
                    "best_state": best_state,
                    "history": history,
                    "seconds": spent + time.perf_counter() - start,
                })  # fmt: skip
            if stop:
                break
    except KeyboardInterrupt:
        if best_state is None:  # not one whole epoch: nothing worth keeping
            raise
        interrupted = True
    finally:
        if synced:
            for n in names:
                heads.heads[n] = _plain_batchnorm(heads.heads[n])
        heads.to(home)
    if best_state is not None:
        for m, s in zip([heads.tail] + [heads.heads[n] for n in names], best_state, strict=True):
            m.load_state_dict(s)
    heads.eval()
    return FitResult(targets, len(history), best_epoch, spent + time.perf_counter() - start,
                     history, interrupted)  # fmt: skip


def schedule(
    opt: torch.optim.Optimizer, config: TrainConfig
) -> torch.optim.lr_scheduler.LRScheduler | torch.optim.lr_scheduler.ReduceLROnPlateau:
    """`config.schedule`'s learning-rate schedule, stepped once per epoch: "plateau" (× the
    plateau factor after `plateau_patience` epochs without a better validation MAE, down to
    `min_lr`) or "cosine" (epoch e of N = `max_epochs`, from 0, trains at min_lr + (lr −
    min_lr)·(1 + cos(π e / N)) / 2: `lr` first, `min_lr` after the last)."""
    if config.schedule == "cosine":
        return torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=config.max_epochs,
                                                          eta_min=config.min_lr)  # fmt: skip
    return torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt,
        mode="min",
        factor=config.plateau_factor,
        patience=config.plateau_patience,
        min_lr=config.min_lr,
    )


def device_pool(pool: torch.Tensor, device: torch.device, share: float = 0.5) -> torch.Tensor:
    """`pool` where the epochs read it from: on a CUDA `device` whole when it takes less than
    `share` of the memory free there (no copy per batch); else where it is, each batch then
    gathered into pinned memory and copied without blocking (`_rows`)."""
    if device.type != "cuda":
        return pool
    free, _ = torch.cuda.mem_get_info(device)
    if pool.numel() * pool.element_size() < share * free:
        return pool.to(device)
    return pool


class _Trained(torch.nn.Module):
    """The modules a fit trains, as one module whose forward is `PoseHeads.raw` for them:
    what DistributedDataParallel wraps (it must see every trained parameter used)."""

    def __init__(self, heads: PoseHeads, modules: list[torch.nn.Module], only: str | None):
        super().__init__()
        self.trained = torch.nn.ModuleList(modules)
        self._heads = [heads]  # in a list: not registered twice
        self.only = only

    def forward(
        self, feats: torch.Tensor, ahead: tuple[int, torch.Tensor] | None
    ) -> dict[str, torch.Tensor]:
        side = None if ahead is None else (ahead[0], ahead[1].float())
        return self._heads[0].raw(feats.float(), self.only, side)


def _rows(source: torch.Tensor, idx: torch.Tensor, device: torch.device) -> torch.Tensor:
    """Rows `idx` of `source` on `device`: gathered there when `source` is, else gathered
    on the host and copied (pinned first on CUDA, so the copy does not block)."""
    if source.device == device:
        return source[idx.to(device)]
    rows = source[idx]
    if device.type == "cuda":
        return rows.pin_memory().to(device, non_blocking=True)
    return rows.to(device)


def _cpu(tree: object) -> object:
    """`tree` (dicts, lists, tensors) with its tensors on the CPU, for checkpoints."""
    if isinstance(tree, torch.Tensor):
        return tree.detach().cpu()
    if isinstance(tree, dict):
        out = type(tree)((k, _cpu(v)) for k, v in tree.items())
        if hasattr(tree, "_metadata"):  # a state_dict's layer versions, which loading reads
            out._metadata = tree._metadata
        return out
    if isinstance(tree, (list, tuple)):
        return type(tree)(_cpu(v) for v in tree)
    return tree


def _rng(device: torch.device) -> dict:
    """The global generators' states (dropout draws from them)."""
    state = {"cpu": torch.get_rng_state()}
    if device.type == "cuda":
        state["cuda"] = torch.cuda.get_rng_state(device)
    return state


def _set_rng(state: dict, device: torch.device) -> None:
    torch.set_rng_state(state["cpu"])
    if device.type == "cuda" and "cuda" in state:  # (another device's: its dropout differs)
        torch.cuda.set_rng_state(state["cuda"], device)


def _plain_batchnorm(module: torch.nn.Module) -> torch.nn.Module:
    """`module` with its SyncBatchNorm layers back to BatchNorm2d, sharing their parameters
    and statistics (so models load and export without a process group)."""
    if isinstance(module, torch.nn.SyncBatchNorm):
        plain = torch.nn.BatchNorm2d(module.num_features, module.eps, module.momentum,
                                     module.affine, module.track_running_stats)  # fmt: skip
        plain.weight, plain.bias = module.weight, module.bias
        plain.running_mean, plain.running_var = module.running_mean, module.running_var
        plain.num_batches_tracked = module.num_batches_tracked
        return plain.train(module.training)
    for name, child in module.named_children():
        module.add_module(name, _plain_batchnorm(child))
    return module


@torch.inference_mode()
def predict_features(
    heads: PoseHeads,
    feats: torch.Tensor | np.ndarray,
    batch: int = 512,
    *,
    progress: bool = False,
    tail_input: tuple[int, torch.Tensor] | None = None,
) -> np.ndarray:
    """Poses (N, 3) (x m, y m, θ rad) from trunk features (N, C, h, w); heads in eval mode.

    `feats` may be a feature cache's memory map: it is read one batch at a time, so a large
    dataset is never copied whole into memory. `tail_input` as for `PoseHeads.raw`, its
    rows those of `feats`. The heads run on their device, each batch copied there.
    """
    heads.eval()
    dev = next(heads.parameters()).device
    parts = []
    with tqdm(total=len(feats), desc="poses", unit="img", disable=not progress, leave=False) as bar:
        for i in range(0, len(feats), batch):
            part = feats[i : i + batch]
            if isinstance(part, np.ndarray):  # copied: the cache's map is read-only
                part = torch.from_numpy(np.array(part))
            ahead = None
            if tail_input is not None:
                ahead = (tail_input[0], tail_input[1][i : i + batch].to(dev).float())
            parts.append(heads(part.to(dev).float(), ahead).cpu())
            bar.update(len(part))
    return torch.cat(parts).double().numpy()


@torch.inference_mode()
def _validate(
    heads: PoseHeads,
    config: TrainConfig,
    targets: tuple[str, ...],
    only: str | None,
    feats: torch.Tensor,
    poses: np.ndarray,
    goals: dict[str, torch.Tensor],
    tail_input: tuple[int, torch.Tensor] | None = None,
    batch: int = VAL_BATCH,
    dtype: torch.dtype | None = None,
) -> dict[str, float | None]:
    """The validation images' loss and MAE from one pass of the heads: "val_loss" (as the
    training loss), "val_mae_x_mm", "val_mae_y_mm", "val_mae_theta_deg" (None for a target
    not in `targets`) and "monitor", what early stopping watches (see `fit`). The heads
    run on their device, under autocast with `dtype` (`device.mixed_precision`)."""
    heads.eval()
    dev = next(heads.parameters()).device
    loss, parts = 0.0, {t: [] for t in targets}
    for i in range(0, len(feats), batch):
        ahead = None
        if tail_input is not None:
            ahead = (tail_input[0], tail_input[1][i : i + batch].to(dev, non_blocking=True).float())
        with autocast(dev, dtype):
            out = heads.raw(feats[i : i + batch].to(dev, non_blocking=True).float(), only, ahead)
        out = {t: v.float() for t, v in out.items()}
        n = len(out[targets[0]])
        loss += n * float(sum(_loss(config, heads.coding, t, out[t], goals[t][i : i + batch])
                              for t in targets))  # fmt: skip
        for t in targets:
            parts[t].append(heads.coding.decode(t, out[t]).cpu())
    result: dict[str, float | None] = {"val_loss": loss / max(len(feats), 1)}
    monitor = 0.0
    if "position" in targets:
        xy = torch.cat(parts["position"]).double().numpy()
        err = np.abs(xy - poses[:, :2])
        result["val_mae_x_mm"], result["val_mae_y_mm"] = (float(v) * 1000.0 for v in err.mean(0))
        monitor += float(err.mean() * 1000.0)
    else:
        result["val_mae_x_mm"] = result["val_mae_y_mm"] = None
    if "orientation" in targets:
        theta = torch.cat(parts["orientation"]).double().numpy()
        pred = np.column_stack([poses[:, :2], theta])
        result["val_mae_theta_deg"] = float(np.abs(heading_errors(poses, pred)).mean())
        monitor += result["val_mae_theta_deg"]
    else:
        result["val_mae_theta_deg"] = None
    result["monitor"] = monitor
    return result
