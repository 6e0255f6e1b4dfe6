"""The training configuration (recorded in model.json) and its presets (``--preset``)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from estimator.model.backbones import build_backbone
from estimator.model.heads import HeadSpec, TargetCoding, head_spec_from_dict
from estimator.model.lite0 import packaged_lite0_path
from estimator.model.network import SKIP_TAIL_BLOCKS
from estimator.options import LOSSES, SCHEDULES, TARGETS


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
    schedule: the learning rate's schedule (``--schedule``): "plateau", × `plateau_factor`
    after `plateau_patience` epochs without a better validation MAE, down to `min_lr`; or
    "cosine", from `lr` down to `min_lr` along `max_epochs`, stepped once per epoch
    (`epochs.schedule`). Early stopping applies to both.
    init: a model directory whose tail and heads (and target coding) each repetition starts
    from instead of random weights (``--init``): a warm start, e.g. on re-rendered data. Its
    architecture must be this configuration's; see `warm_start.init_config`.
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
    schedule: str = "plateau"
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
        if self.schedule not in SCHEDULES:
            raise ValueError(f"schedule {self.schedule!r}: expected one of {', '.join(SCHEDULES)}")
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


def config_from_dict(d: dict) -> TrainConfig:
    """The configuration `TrainConfig.to_dict` gave `d` (model.json's training config); a
    field that an older model.json lacks (``schedule``, …) takes its default."""
    d = dict(d)
    d["head"] = head_spec_from_dict(d["head"])
    d["coding"] = TargetCoding(**d["coding"])
    for k in ("input_size", "targets", "split"):
        d[k] = tuple(d[k]) if d[k] is not None else None
    return TrainConfig(**d)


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
