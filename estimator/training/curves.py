"""A training's curves, epoch by epoch: ``train_log.csv`` in the model directory, written
as the training goes so that an interrupted one leaves them too (docs/estimator.md)."""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

TRAIN_LOG = "train_log.csv"
# One row per epoch. repeat: the repetition (1, 2, …); stage: the targets trained together
# ("position+orientation", or "position" then "orientation" for separate models); losses in
# the training loss's units (LOSS_UNIT_M, LOSS_UNIT_DEG); MAE of the validation images, empty
# for a target the stage does not train; lr: the rate for the next epoch; elapsed_s: seconds
# since the first epoch began.
COLUMNS = ("repeat", "stage", "epoch", "train_loss", "val_loss", "val_mae_x_mm", "val_mae_y_mm",
           "val_mae_theta_deg", "lr", "elapsed_s")  # fmt: skip


class TrainLog:
    """The epochs of one training, kept in `rows` and, with a `path`, appended there as they
    come (the file opened for each row, so what is written is on disk whenever the training
    stops). The file is created with the first row: a training stopped before one whole
    epoch leaves none.

    A training resumed from its checkpoint starts from that checkpoint's `rows`: the file is
    rewritten with them, dropping the rows of epochs run after it, so each epoch is there
    once; elapsed_s goes on from the last row's."""

    def __init__(self, path: Path | None = None, rows: list[dict] | None = None) -> None:
        self.path = path
        self.rows: list[dict] = [dict(r) for r in rows or []]
        self._start = time.perf_counter() - (self.rows[-1]["elapsed_s"] if self.rows else 0.0)
        if path is not None and self.rows:
            write_train_log(path, self.rows)

    def epoch(self, repeat: int, stage: str, curves: dict) -> None:
        """Record one epoch: `curves` as `epochs.fit` reports them."""
        elapsed = time.perf_counter() - self._start
        self.rows.append({"repeat": repeat, "stage": stage, **curves, "elapsed_s": elapsed})
        if self.path is not None:
            _append(self.path, self.rows[-1], first=len(self.rows) == 1)


def write_train_log(path: Path, rows: list[dict]) -> Path | None:
    """Write `rows` (`TrainLog.rows`) as a whole train_log.csv; returns its path, None when
    there are no rows (and so no file)."""
    for i, row in enumerate(rows):
        _append(path, row, first=i == 0)
    return path if rows else None


def _append(path: Path, row: dict, first: bool) -> None:
    """Append `row` to the log at `path`; the `first` row starts it afresh, with the header."""
    if first:
        path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w" if first else "a", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, COLUMNS, extrasaction="ignore")
        if first:
            writer.writeheader()
        writer.writerow({k: _cell(row.get(k)) for k in COLUMNS})


def read_train_log(path: Path) -> list[dict]:
    """The rows of a train_log.csv: repeat and epoch as int, stage as str, the rest as float
    (NaN where empty)."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        return [{k: _parsed(k, v) for k, v in r.items() if k in COLUMNS} for r in csv.DictReader(f)]


def _cell(v: object) -> object:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{v:.6g}" if isinstance(v, float) else v


def _parsed(column: str, text: str) -> int | str | float:
    if column in ("repeat", "epoch"):
        return int(text)
    if column == "stage":
        return text
    return float(text) if text else math.nan
