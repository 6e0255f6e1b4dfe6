"""Training under torchrun: 2 processes with gloo on this CPU give the model 1 process gives on
the same data and global batch."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

from estimator.data.images import load_image
from estimator.model.inference import PoseEstimator
from estimator.training.checkpoint import CHECKPOINT
from simtwo_bridge.cli import main

# 160 training images in batches of 45: the last batch of 25 splits 13 + 12 over two ranks,
# so each rank's loss must weigh by its share for the mean to be the batch's. The pooled head
# has no batch norm: SyncBatchNorm needs a GPU in this torch (2.13), and on the CPU each rank
# would normalise by its half batch's statistics, not the same computation (see `distributed`).
ARGS = ["--head", "pooled", "--repeats", "1", "--epochs", "3", "--batch-size", "45", "--quiet"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_two_processes_train_the_model_of_one(tiny: Path, tmp_path: Path) -> None:
    """The same model: its weights within 2e-3 of their norm, its poses within 1e-3 mm, 1e-3°.

    The ranks' gradients are the same sums as one process's in another order (each rank sums
    its rows, then gloo adds the two in float32): they differ by a few units of float32's
    last place. Adam divides each weight's step by its gradient's RMS, so where a gradient is
    at that rounding level (units a ReLU shuts off for every image) the two runs step
    differently by up to lr per step: single weights may differ far more than rounding, but
    only weights that hardly act on the output. So the test compares the weights as one
    vector (measured here: 1e-4 of its norm) and the poses on the test images (2e-6 mm,
    5e-5°). Each rank's mean loss counted alike instead of by its share (23 and 22 rows of
    45) gave 2e-2 and 0.8 mm, 49°: far outside.
    """
    one = tmp_path / "one"
    assert main(["train", str(tiny), "--out", str(one), *ARGS]) == 0
    two = tmp_path / "two"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}  # two ranks on two cores
    run = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2",
         "--master-addr", "127.0.0.1", "--master-port", str(_free_port()),
         "-m", "simtwo_bridge", "train", str(tiny), "--out", str(two), *ARGS],
        capture_output=True, text=True, env=env, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    assert not (two / CHECKPOINT).exists()
    assert run.stdout.count("wrote ") == 1  # rank 0 reports, and writes
    a = torch.load(one / "weights.pt", weights_only=True)
    b = torch.load(two / "weights.pt", weights_only=True)
    assert a.keys() == b.keys()
    wa, wb = (torch.cat([w[k].flatten().double() for k in sorted(a)]) for w in (a, b))
    assert float((wa - wb).norm() / wa.norm()) < 2e-3
    test = json.loads((one / "split.json").read_text())["test"]
    images = [load_image(tiny / f) for f in test]
    pa, pb = (PoseEstimator.load(m).predict_batch(images) for m in (one, two))
    assert np.abs(pa[:, :2] - pb[:, :2]).max() < 1e-6  # m
    assert np.abs(np.degrees(np.angle(np.exp(1j * (pa[:, 2] - pb[:, 2]))))).max() < 1e-3
