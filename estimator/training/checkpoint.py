"""A training's checkpoint: what it takes to go on after an interruption (Ctrl-C, a killed
process, a full disk) exactly as if there had been none.

Written after every epoch under a temporary name and renamed (`files.replacing`), so the
file is always one whole epoch's. It holds plain data only (dicts, lists, numbers, strings,
CPU tensors), read with ``torch.load(weights_only=True)``:

- ``fingerprint``: what the training depends on (`fingerprint`), checked before resuming;
- ``repetitions``: each finished repetition's weights (its `PoseHeads` state) and fits;
- ``current``: the repetition and target group in training, the heads' weights after the
  last epoch, the group's finished before it in that repetition, and the epoch loop's state
  (`epochs.fit`'s ``on_checkpoint``: epochs done, optimizer, schedule, random generators,
  best epoch and its weights, history);
- ``curves``: the rows of the training curves so far (`curves.TrainLog`).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from estimator.files import replacing
from estimator.model.features import TrunkKey
from estimator.training.config import TrainConfig
from estimator.training.epochs import FitResult

CHECKPOINT = "checkpoint.pt"  # in the model directory while `train` runs
FORMAT = 1


class CheckpointMismatch(ValueError):
    """A checkpoint of another training: `differences` says what (``lr 0.001 → 0.0005``)."""

    def __init__(self, path: Path, differences: list[str]) -> None:
        self.path, self.differences = path, differences
        super().__init__(f"{path}: the checkpoint of another training ({'; '.join(differences)}); "
                         "delete it to start this one afresh")  # fmt: skip


def fingerprint(config: TrainConfig, files: list[str], poses: np.ndarray, key: TrunkKey) -> dict:
    """What a training's result depends on: its configuration, the usable images and their
    poses, and the trunk (`TrunkKey`); not the device it runs on."""
    return {
        "config": _plain(config.to_dict()),
        "files_sha256": hashlib.sha256("\n".join(files).encode()).hexdigest(),
        "poses_sha256": hashlib.sha256(np.ascontiguousarray(poses, np.float64)).hexdigest(),
        "trunk": _plain(key.to_dict()),
    }


def differences(saved: dict, current: dict) -> list[str]:
    """What differs between two fingerprints, for people: ``lr 0.001 → 0.0005``, …"""
    out = []
    mine, theirs = saved.get("config", {}), current["config"]
    for k in [*theirs, *(k for k in mine if k not in theirs)]:
        if mine.get(k) != theirs.get(k):
            out.append(f"{k} {_shown(mine.get(k))} → {_shown(theirs.get(k))}")
    if saved.get("files_sha256") != current["files_sha256"]:
        out.append("other usable images (the dataset, its manifest or --keep-ambiguous)")
    elif saved.get("poses_sha256") != current["poses_sha256"]:
        out.append("other poses of the images")
    if saved.get("trunk") != current["trunk"]:
        out.append(f"trunk {_shown(saved.get('trunk'))} → {_shown(current['trunk'])}")
    return out


def read_checkpoint(path: str | Path, expected: dict) -> dict | None:
    """The checkpoint at `path` when it is one of the training `expected` fingerprints; None
    when there is no file. CheckpointMismatch for another training's, ValueError for a file
    that is no checkpoint."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds for a foreign or damaged file
        raise ValueError(f"{path}: not a readable checkpoint ({e}); delete it to start "
                         "afresh") from e  # fmt: skip
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: not a checkpoint of format {FORMAT}; delete it to start afresh")
    found = differences(state["fingerprint"], expected)
    if found:
        raise CheckpointMismatch(path, found)
    return state


def write_checkpoint(path: str | Path, state: dict) -> None:
    """Write `state` (``format`` added) to `path` whole or not at all."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        torch.save({"format": FORMAT, **state}, tmp)


def resumed_at(state: dict) -> tuple[int, int, int]:
    """(repetition, group, epoch) a checkpoint resumes at, each counted from 1; the epoch is
    the one after the last done (past the end when that fit finished)."""
    current = state["current"]
    return current["repetition"] + 1, current["group"] + 1, current["fit"]["epochs"] + 1


def fit_record(fit: FitResult) -> dict:
    """`fit` as plain data (`fit_from_record` reads it)."""
    return {**asdict(fit), "targets": list(fit.targets)}


def fit_from_record(record: dict) -> FitResult:
    return FitResult(**{**record, "targets": tuple(record["targets"])})


def _plain(d: dict) -> dict:
    """`d` as JSON has it (tuples as lists): how fingerprints compare."""
    return json.loads(json.dumps(d))


def _shown(v: object) -> str:
    return json.dumps(v, ensure_ascii=False) if isinstance(v, (dict, list, str)) else str(v)
