"""Warm starts (``--init``): training that goes on from a saved model, its architecture kept
or grown (more fine-tuned blocks, a wider head, an added skip), and its held-out images kept
out of training."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from estimator.data.dataset import DATASET_JSON, Dataset
from estimator.data.sampling import spec_of
from estimator.model.features import TrunkKey
from estimator.model.heads import head_spec_from_dict, widens
from estimator.model.modeldir import (
    MODEL_JSON,
    SPLIT,
    ModelError,
    load_model,
    read_model_info,
    read_split,
)
from estimator.model.network import PoseHeads
from estimator.training.config import TrainConfig, config_from_dict
from estimator.training.epochs import set_trainable
from estimator.training.splits import HeldParts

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
    info = read_model_info(model_dir)
    try:
        base = config_from_dict({**info.training_config, "init": None})
    except (KeyError, TypeError, ValueError) as e:
        raise ModelError(f"{Path(model_dir) / MODEL_JSON}: no usable training configuration "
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


def warm_heads(
    config: TrainConfig, key: TrunkKey, backbone: torch.nn.Module, trunk_shape: tuple[int, ...]
) -> PoseHeads:
    """The tail and heads of `config.init`, trainable, checked against this run's trunk.

    When this run fine-tunes more blocks than that model did, the blocks in front of its tail
    are `backbone`'s (ImageNet) ones: its tail's input is then their output, as it was. When
    this run's head is wider (`heads.widens`), the heads grow, computing what they did; when
    it adds skip, the tail reaches back to the stride-16 map the same way and the heads gain
    its columns at zero (`heads.with_skip`)."""
    loaded = load_model(config.init, device="cpu")  # where training keeps its heads between fits
    theirs = loaded.info.trunk_key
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
    theirs_head = head_spec_from_dict(loaded.info.network["head"])
    if widens(theirs_head, config.head):
        heads.widen(theirs_head, config.head)
    if config.head.skip and not theirs_head.skip:
        heads.add_skip(config.head, trunk_shape)
    set_trainable(heads, config.tail_blocks)
    return heads


def held_out(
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
    theirs = spec_of(read_model_info(model_dir).trained_on.sampling,
                     f'{Path(model_dir) / MODEL_JSON}: "dataset": "sampling"')  # fmt: skip
    ours = spec_of(ds.info.sampling, f'{ds.folder / DATASET_JSON}: "sampling"')
    if theirs is not None and not (ours is not None and theirs.shares_poses(ours)):
        log(f"{model_dir} learnt another sampling of the field (or another shard of it), so "
            "its test images are not these: random splits, whose test part may hold poses it "
            "learnt")  # fmt: skip
        return None
    test, validation = read_split(model_dir)
    tested = set(test)
    validated = None if validation is None else set(validation)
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
        log(f"{Path(model_dir) / SPLIT} names none of these images as validated on: a random "
            f"validation part, which may hold images {model_dir} learnt")  # fmt: skip
    return HeldParts(mask, val)
