"""Training the pose heads on cached trunk features, with the paper's protocol.

The protocol (paper §3.3): split the usable images 80/10/10 into train, validation and test;
train with Adam, reducing the learning rate on a plateau of the validation MAE and stopping
early when it no longer improves; measure on the test part; repeat with new random splits and
report mean ± std. The model of the first repetition is the one saved.
"""

from __future__ import annotations

import copy
import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from estimator.data.dataset import Dataset, open_dataset
from estimator.metrics import PoseMetrics, heading_errors, pose_metrics
from estimator.model.backbones import build_backbone, packaged_lite0_path
from estimator.model.features import TrunkKey, file_sha256, trunk_features
from estimator.model.heads import HeadSpec, TargetCoding, head_spec_from_dict, widens
from estimator.model.network import SKIP_TAIL_BLOCKS, PoseHeads, Tail, Trunk, frozen
from estimator.options import LOSSES, TARGETS


@dataclass(frozen=True)
class TrainConfig:
    """Everything a training run depends on (recorded in model.json).

    input_size: (width, height) px the images are resized to, None for as stored.
    joint: one head for all targets (one backbone pass, one model) instead of one per target.
    loss: ``mse``; ``huber`` (quadratic up to 3 mm or 1°, linear beyond, so a few gross
    errors do not dominate); or ``l1`` (the absolute error: what MAE measures, for errors
    well under 3 mm where Huber is all quadratic); residuals in units of 3 mm and 1°
    (LOSS_UNIT_M, LOSS_UNIT_DEG).
    standardize: code positions by the training part's mean and standard deviation instead
    of `coding`'s fixed scale (measured: much faster convergence, see docs/benchmarks.md).
    tail_blocks: EfficientNet blocks trained with the heads (``--finetune``); 0 keeps the whole
    backbone frozen. A head with skip cuts the trunk at the stride-16 map whatever this is
    (`cut_blocks`): the blocks between that map and the trained ones stay frozen.
    augment: perturbed copies of every training image trained on besides the image itself
    (``--augment``; `perturb.augment`: brightness, contrast, blur, noise, occlusion, JPEG),
    their trunk features cached like the clean ones; validation and test images stay clean.
    weight_decay: decoupled weight decay (AdamW) per unit learning rate on the tail's and
    heads' weight matrices and kernels (``--weight-decay``); 0 is plain Adam. Biases and
    batch-norm scales are not decayed.
    init: a model directory whose tail and heads (and target coding) each repetition starts
    from instead of random weights (``--init``): a warm start, e.g. on re-rendered data. Its
    architecture must be this configuration's; see `init_config`.
    """

    preset: str = "default"
    backbone: str = "efficientnet_lite0"
    weights: str | None = None
    input_size: tuple[int, int] | None = None
    head: HeadSpec = field(default_factory=HeadSpec)
    coding: TargetCoding = field(default_factory=TargetCoding)
    targets: tuple[str, ...] = TARGETS
    joint: bool = True
    loss: str = "huber"
    lr: float = 1e-3
    batch_size: int = 64
    max_epochs: int = 200
    early_stop: int = 10
    plateau_factor: float = 0.8
    plateau_patience: int = 3
    min_lr: float = 1e-8
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)
    repeats: int = 3
    seed: int = 0
    tail_blocks: int = 0
    keep_ambiguous: bool | None = None
    standardize: bool = True
    augment: int = 0
    weight_decay: float = 0.0
    init: str | None = None

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"loss {self.loss!r}: expected one of {', '.join(LOSSES)}")
        bad = [t for t in self.targets if t not in TARGETS]
        if bad or not self.targets:
            raise ValueError(f"targets {self.targets}: expected some of {', '.join(TARGETS)}")
        if self.repeats < 1:
            raise ValueError(f"repeats {self.repeats}: expected at least 1")
        if abs(sum(self.split) - 1) > 1e-9 or min(self.split) <= 0:
            raise ValueError(f"split {self.split}: expected three positive fractions summing to 1")
        if self.augment < 0:
            raise ValueError(f"augment {self.augment}: expected 0 or more copies")
        if not (math.isfinite(self.weight_decay) and self.weight_decay >= 0):
            raise ValueError(f"weight_decay {self.weight_decay}: expected a finite 0 or more")
        if self.tail_blocks and not self.joint:
            raise ValueError("fine-tuning trains one shared tail: it needs a joint head")
        if self.head.skip and (self.backbone != "efficientnet_lite0"
                               or self.tail_blocks > SKIP_TAIL_BLOCKS):  # fmt: skip
            raise ValueError(
                f"head skip: the stride-16 map is efficientnet_lite0's, in front of "
                f"its last {SKIP_TAIL_BLOCKS} blocks; fine-tune at most that many"
            )

    @property
    def cut_blocks(self) -> int:
        """Backbone blocks left out of the frozen trunk: the fine-tuned ones, or with skip the
        blocks after the stride-16 map."""
        return max(self.tail_blocks, SKIP_TAIL_BLOCKS) if self.head.skip else self.tail_blocks

    def to_dict(self) -> dict:
        d = asdict(self)
        d["input_size"] = list(self.input_size) if self.input_size else None
        d["targets"] = list(self.targets)
        d["split"] = list(self.split)
        return d


PRESET_CONFIGS: dict[str, TrainConfig] = {
    # The paper's models: VGG16's convolutions frozen, the 4096-4096-1072 head, one model per
    # target, x and y in millimetres, θ as one number (degrees: the unit it is reported in),
    # Keras' defaults where the paper names none (MSE loss, batch 32, input 224×224).
    "paper": TrainConfig(
        preset="paper",
        backbone="vgg16",
        input_size=(224, 224),
        head=HeadSpec(kind="paper", dropout=0.2),
        coding=TargetCoding(position_scale=(1000.0, 1000.0), angle="degrees"),
        standardize=False,
        joint=False,
        loss="mse",
        lr=5e-4,
        batch_size=32,
    ),
    # EfficientNet-Lite0 features with their spatial layout, one head for the whole pose,
    # θ on the circle, standardised positions, a loss robust to gross errors.
    "default": TrainConfig(),
}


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


def resolve_config(preset: str, **overrides) -> TrainConfig:
    """The preset's configuration with the given fields replaced (None values ignored)."""
    try:
        base = PRESET_CONFIGS[preset]
    except KeyError:
        known = ", ".join(PRESET_CONFIGS)
        raise ValueError(f"preset {preset!r}: expected one of {known}") from None
    return replace(base, **{k: v for k, v in overrides.items() if v is not None})


def weights_path(config: TrainConfig) -> Path:
    """The backbone weights file the configuration uses."""
    if config.weights is not None:
        return Path(config.weights)
    if config.backbone == "efficientnet_lite0":
        return packaged_lite0_path()
    # build_backbone says what to do about the missing file.
    build_backbone(config.backbone, None)
    raise AssertionError("unreachable")


# What a warm start takes from its model: the configuration fields that fix the architecture.
# tail_blocks may grow: the blocks added in front of the model's tail start from ImageNet;
# the head's dropout may change (no weights).
ARCHITECTURE = ("backbone", "weights", "input_size", "head", "targets", "joint", "tail_blocks")


def init_config(model_dir: str | Path, **overrides) -> TrainConfig:
    """The configuration of a warm start from `model_dir`: that model's training configuration
    with `overrides` (None values ignored) replacing what may change (epochs, learning rate,
    seeds, repeats, loss, more fine-tuned blocks, …) and `init` set; ValueError when an
    override would change the architecture otherwise: more fine-tuned blocks and a wider head
    of the same kind (`heads.widens`) may be asked for."""
    from estimator.model.modeldir import read_info

    info = read_info(model_dir)
    try:
        d = dict(info["training"]["config"])
        d["head"] = HeadSpec(**d["head"])
        d["coding"] = TargetCoding(**{k: tuple(v) if isinstance(v, list) else v
                                      for k, v in d["coding"].items()})  # fmt: skip
        for k in ("input_size", "targets", "split"):
            d[k] = tuple(d[k]) if d[k] is not None else None
        d["init"] = None
        base = TrainConfig(**d)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{Path(model_dir) / 'model.json'}: no usable training configuration "
                         f"to start from ({e!r})") from e  # fmt: skip
    given = {k: v for k, v in overrides.items() if v is not None}
    for k in ARCHITECTURE:
        deeper = k == "tail_blocks" and given.get(k, 0) > base.tail_blocks
        mine = given.get(k)
        if k == "head" and mine is not None:  # dropout has no weights: it may change
            mine = replace(mine, dropout=base.head.dropout)
            # wider, like deeper, keeps what the model computes; so does an added skip
            added = not base.head.skip and replace(mine, skip=0) == base.head
            deeper = widens(base.head, mine) or added
        if k in given and mine != getattr(base, k) and not deeper:
            raise ValueError(f"{k} {given[k]!r} differs from the {getattr(base, k)!r} of "
                             f"{model_dir}, which --init starts from")  # fmt: skip
    return replace(base, **given, init=str(model_dir))


def _warm_heads(
    config: TrainConfig, key: TrunkKey, backbone: torch.nn.Module, trunk_shape: tuple[int, ...]
) -> PoseHeads:
    """The tail and heads of `config.init`, trainable, checked against this run's trunk.

    When this run fine-tunes more blocks than that model did, the blocks in front of its tail
    are `backbone`'s (ImageNet) ones: its tail's input is then their output, as it was. When
    this run's head is wider (`heads.widens`), the heads grow, computing what they did; when
    it adds skip, the tail reaches back to the stride-16 map the same way and the heads gain
    its columns at zero (`heads.with_skip`)."""
    from estimator.model.modeldir import load_model

    loaded = load_model(config.init)
    theirs = loaded.info.get("trunk_key", {})
    k = int(theirs.get("tail_blocks", -1)) if isinstance(theirs, dict) else -1
    if k < 0 or k > config.cut_blocks or theirs != replace(key, tail_blocks=k).to_dict():
        raise ValueError(f"{config.init}: its frozen backbone ({theirs}) is not this run's "
                         f"({key.to_dict()}), so its heads do not fit these features")  # fmt: skip
    heads = copy.deepcopy(loaded.model.heads)
    for m in heads.modules():  # dropout has no weights: a warm start may change it
        if isinstance(m, torch.nn.Dropout):
            m.p = config.head.dropout
    if config.cut_blocks > k:
        heads.tail = heads.tail.deepened(copy.deepcopy(backbone), config.cut_blocks)
    theirs_head = head_spec_from_dict(loaded.info["network"]["head"])
    if widens(theirs_head, config.head):
        heads.widen(theirs_head, config.head)
    if config.head.skip and not theirs_head.skip:
        heads.add_skip(config.head, trunk_shape)
    _set_trainable(heads, config.tail_blocks)
    return heads


def _set_trainable(heads: PoseHeads, trained: int) -> None:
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


def train(
    dataset: str | Path | Dataset,
    config: TrainConfig,
    *,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> TrainResult:
    """Run the protocol on a dataset directory; nothing is written but the feature cache.

    Poses are (x m, y m, θ rad) in SimTwo's world frame; see `modeldir.save_model` to keep
    the result.
    """
    ds = dataset if isinstance(dataset, Dataset) else open_dataset(dataset)
    rows = ds.training_rows(config.keep_ambiguous)
    if len(rows) < 10:
        raise ValueError(f"{ds.folder}: {len(rows)} usable images; at least 10 are needed")
    files = [r.file for r in rows]
    poses = np.array([(r.x, r.y, r.theta) for r in rows], dtype=np.float64)
    wpath = weights_path(config)
    backbone = build_backbone(config.backbone, wpath)
    trunk = frozen(Trunk(backbone, config.cut_blocks))
    size = config.input_size or (int(ds.info["image"]["width"]), int(ds.info["image"]["height"]))
    key = TrunkKey(config.backbone, file_sha256(wpath), tuple(size), config.cut_blocks)
    log(f"{ds.folder}: {len(rows)} images; features of {config.backbone}")
    pool = _pool(ds, files, trunk, key, config, progress, log)  # row i + c·n: image i's copy c
    feats = pool[: len(files)]
    shape = tuple(feats.shape[1:])
    # With skip the trunk ends at the stride-16 map, in front of frozen blocks of the tail:
    # their output is cached too (the trunk cut in front of the trained blocks gives it), so
    # no epoch runs them.
    tail_pool = None
    if config.cut_blocks > config.tail_blocks:
        log(f"features in front of the {config.tail_blocks} trained blocks")
        tail_pool = _pool(ds, files, frozen(Trunk(backbone, config.tail_blocks)),
                          replace(key, tail_blocks=config.tail_blocks), config, progress,
                          log)  # fmt: skip
    pool_poses = np.tile(poses, (config.augment + 1, 1))
    held = _held_out(config.init, ds, files, log) if config.init is not None else None
    reps, stopped = [], False
    for r in range(config.repeats):
        seed = config.seed + r
        if held is None:
            tr, va, te = split_indices(len(rows), config.split, seed)
        else:
            tr, va, te = _split_around(held, config.split, seed)
        torch.manual_seed(seed)
        if config.init is not None:
            # its coding too: the weights are fitted to it
            heads = _warm_heads(config, key, backbone, shape)
        else:
            heads = _fresh_heads(config, backbone, shape, poses[tr, :2])
        if tail_pool is not None:
            _check_frozen_front(heads.tail, backbone, config.tail_blocks)
        groups = [config.targets] if config.joint else [(t,) for t in config.targets]
        fits = []
        for group in groups:
            desc = f"repeat {r + 1}/{config.repeats} {'+'.join(group)}"
            tr_pool = np.concatenate([tr + c * len(files) for c in range(config.augment + 1)])
            fits.append(fit(heads, group, pool, pool_poses, tr_pool, va, config, desc, progress,
                            seed, tail_pool))  # fmt: skip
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
    return TrainResult(config, ds, files, poses, trunk, key, reps, interrupted=stopped)


def _pool(
    ds: Dataset,
    files: list[str],
    trunk: Trunk,
    key: TrunkKey,
    config: TrainConfig,
    progress: bool,
    log: Callable[[str], None],
) -> torch.Tensor:
    """The trunk's cached features of `files`, then of each perturbed copy of them
    (`config.augment`), as one float16 tensor in memory: row i + c·n is image i's copy c."""
    parts = [np.array(trunk_features(ds, files, trunk, key, progress=progress))]
    for c in range(config.augment):
        log(f"features of perturbed copy {c + 1}/{config.augment}")
        copy_key = replace(key, augment=(config.seed, c))
        parts.append(np.array(trunk_features(ds, files, trunk, copy_key, progress=progress)))
    return torch.from_numpy(np.concatenate(parts) if len(parts) > 1 else parts[0])


def _check_frozen_front(tail: Tail, backbone: torch.nn.Module, trained: int) -> None:
    """The tail's frozen blocks (those in front of its last `trained`) must be the backbone's
    own, or the cached features in front of the trained blocks would not be their output.
    `init_config` ensures it: a warm start never trains fewer blocks than its model did."""
    n = len(backbone._blocks)
    front = list(tail.blocks)[: tail.tail_blocks - trained]
    pairs = list(zip(front, backbone._blocks[n - tail.tail_blocks : n - trained], strict=True))
    if not trained:
        pairs += [(tail.conv_head, backbone._conv_head), (tail.bn, backbone._bn1)]
    for mine, theirs in pairs:
        other = theirs.state_dict()
        if any(not torch.equal(t, other[k]) for k, t in mine.state_dict().items()):
            raise AssertionError("a frozen block of the tail is not the backbone's")


@dataclass(frozen=True)
class HeldParts:
    """The parts of a dataset a warm start keeps from its model's split.json, as masks over
    the dataset's usable images: those it was tested on, and those it was validated on
    (None where its split.json does not say)."""

    test: np.ndarray
    validation: np.ndarray | None


def _held_out(
    model_dir: str, ds: Dataset, files: list[str], log: Callable[[str], None]
) -> HeldParts | None:
    """Which of `files` the model in `model_dir` was tested and validated on (its split.json);
    None when it was tested on none of them. A warm start keeps the tested images out of
    training, or its test part would hold images its model learnt (or their re-renders), and
    validates on the validated ones, or the epoch it keeps would be chosen on images its
    model learnt.

    File names stand for grid indices, so they name the same poses only in datasets of the
    same grid (a re-render at another attitude, say, or a shard; `shares_poses`); on
    another grid they do not, and the splits are random."""
    from estimator.data.sampling import spec_of
    from estimator.model.modeldir import read_info

    theirs = spec_of(read_info(model_dir).get("dataset", {}).get("sampling"),
                     f'{Path(model_dir) / "model.json"}: "dataset": "sampling"')  # fmt: skip
    ours = spec_of(ds.info.get("sampling"), f'{ds.folder / "dataset.json"}: "sampling"')
    if theirs is not None and not (ours is not None and theirs.shares_poses(ours)):
        log(f"{model_dir} learnt another sampling of the field (or another shard of it), so "
            "its test images are not these: random splits, whose test part may hold poses it "
            "learnt")  # fmt: skip
        return None
    path = Path(model_dir) / "split.json"
    try:
        split = json.loads(path.read_text())
        tested = set(split["test"])
        validated = set(split["validation"]) if "validation" in split else None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: the warm start's test images are not readable ({e})") from e
    mask = np.array([f in tested for f in files])
    if not mask.any():
        log(f"{model_dir} was tested on none of these images: random splits")
        return None
    log(f"test part: the {int(mask.sum())} images {model_dir} was tested on")
    val = None if validated is None else np.array([f in validated for f in files]) & ~mask
    if val is not None and val.any():
        log(f"validation part: the {int(val.sum())} images {model_dir} was validated on")
    else:
        val = None
        log(f"{path} names none of these images as validated on: a random validation part, "
            f"which may hold images {model_dir} learnt")  # fmt: skip
    return HeldParts(mask, val)


def _split_around(
    held: HeldParts, fractions: tuple[float, float, float], seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Train and validation parts of the images outside `held.test`: the validation part is
    `held.validation` where it is known, else drawn at random in the proportion of
    `fractions`; the test part is `held.test`."""
    test = np.flatnonzero(held.test)
    if held.validation is not None:
        return np.flatnonzero(~held.test & ~held.validation), np.flatnonzero(held.validation), test
    rest = np.flatnonzero(~held.test)
    order = rest[np.random.default_rng(seed).permutation(len(rest))]
    n_val = max(1, round(len(rest) * fractions[1] / (fractions[0] + fractions[1])))
    if len(rest) - n_val < 1:
        raise ValueError(f"{len(rest)} images outside the test part cannot be split {fractions}")
    return order[n_val:], order[:n_val], test


def _fresh_heads(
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
    _set_trainable(heads, config.tail_blocks)  # the copy of the frozen backbone had them off
    return heads


def split_indices(
    n: int, fractions: tuple[float, float, float], seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random split of range(n) into train, validation and test parts by `fractions`."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, round(n * fractions[1]))
    n_test = max(1, round(n * fractions[2]))
    n_train = n - n_val - n_test
    if n_train < 1:
        raise ValueError(f"{n} images cannot be split {fractions}")
    return order[:n_train], order[n_train : n_train + n_val], order[n_train + n_val :]


def _tail_output_shape(tail: Tail, trunk_shape: tuple[int, ...]) -> tuple[int, int, int]:
    with torch.inference_mode():
        c, h, w = tail(torch.zeros(1, *trunk_shape)).shape[1:]
    return int(c), int(h), int(w)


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
) -> FitResult:
    """Train the tail and the heads of `targets` in place; the best validation epoch is kept,
    also when Ctrl-C stops the training after at least one whole epoch.

    `tail_feats`, rows as `feats`: the input of the tail's `config.tail_blocks` trained
    blocks, where its blocks in front of them are frozen (a head with skip); they then
    never run. The monitor is the validation MAE in mm for position and in degrees (on the
    circle) for orientation, summed when training both at once.
    """
    start = time.perf_counter()
    only = None if heads.joint else targets[0]
    names = ["joint"] if heads.joint else list(targets)
    modules = [heads.tail] + [heads.heads[n] for n in names]
    opt = optimizer([p for m in modules for p in m.parameters() if p.requires_grad], config)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        opt,
        mode="min",
        factor=config.plateau_factor,
        patience=config.plateau_patience,
        min_lr=config.min_lr,
    )
    poses_t = torch.from_numpy(poses).float()
    goals = {t: heads.coding.encode(t, poses_t) for t in targets}
    gen = torch.Generator().manual_seed(seed)
    val_feats = feats[torch.from_numpy(val_idx)]  # gathered once, read every epoch
    k = config.tail_blocks
    val_tail = None if tail_feats is None else (k, tail_feats[torch.from_numpy(val_idx)])
    best, best_state, best_epoch, history = math.inf, None, 0, []
    bar = tqdm(range(config.max_epochs), desc=desc, unit="epoch", disable=not progress, leave=False)
    interrupted = False
    try:
        for epoch in bar:
            for m in modules:
                m.train()
            heads.tail.eval()  # fine-tuned blocks keep their ImageNet batch-norm statistics
            order = torch.from_numpy(train_idx)[torch.randperm(len(train_idx), generator=gen)]
            total, count = 0.0, 0
            for i in range(0, len(order), config.batch_size):
                idx = order[i : i + config.batch_size]
                if len(idx) < 2 and i:
                    continue  # a batch of one cannot go through the heads' batch norm
                ahead = None if tail_feats is None else (k, tail_feats[idx].float())
                out = heads.raw(feats[idx].float(), only, ahead)
                loss = sum(_loss(config, heads.coding, t, out[t], goals[t][idx]) for t in targets)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
                count += len(idx)
            monitor = _val_mae(heads, targets, val_feats, poses[val_idx], val_tail)
            sched.step(monitor)
            history.append(
                {"epoch": epoch + 1, "loss": total / max(count, 1), "val_mae": monitor,
                 "lr": opt.param_groups[0]["lr"]}
            )  # fmt: skip
            bar.set_postfix(val_mae=f"{monitor:.2f}")
            if monitor < best:  # the state first: an interruption between the two keeps a pair
                best_state = copy.deepcopy([m.state_dict() for m in modules])
                best, best_epoch = monitor, epoch + 1
            elif epoch + 1 - best_epoch >= config.early_stop:
                break
    except KeyboardInterrupt:
        if best_state is None:  # not one whole epoch: nothing worth keeping
            raise
        interrupted = True
    if best_state is not None:
        for m, s in zip(modules, best_state, strict=True):
            m.load_state_dict(s)
    for m in modules:
        m.eval()
    return FitResult(targets, len(history), best_epoch, time.perf_counter() - start, history,
                     interrupted)  # fmt: skip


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
    rows those of `feats`.
    """
    heads.eval()
    parts = []
    with tqdm(total=len(feats), desc="poses", unit="img", disable=not progress, leave=False) as bar:
        for i in range(0, len(feats), batch):
            part = feats[i : i + batch]
            if isinstance(part, np.ndarray):  # copied: the cache's map is read-only
                part = torch.from_numpy(np.array(part))
            ahead = None
            if tail_input is not None:
                ahead = (tail_input[0], tail_input[1][i : i + batch].float())
            parts.append(heads(part.float(), ahead))
            bar.update(len(part))
    return torch.cat(parts).double().numpy()


def _val_mae(
    heads: PoseHeads,
    targets: tuple[str, ...],
    feats: torch.Tensor,
    poses: np.ndarray,
    tail_input: tuple[int, torch.Tensor] | None = None,
) -> float:
    pred = predict_features(heads, feats, tail_input=tail_input)
    total = 0.0
    if "position" in targets:
        total += float(np.abs(pred[:, :2] - poses[:, :2]).mean() * 1000.0)
    if "orientation" in targets:
        total += float(np.abs(heading_errors(poses, pred)).mean())
    return total
