"""Training on a device, with mixed precision, resumed from its checkpoint, and with a cosine
schedule, on the tiny dataset of the bundled scene (this machine's CPU)."""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

import estimator.training.epochs as epochs
import estimator.training.train as training
from estimator.data.dataset import open_dataset
from estimator.model.features import TrunkKey, trunk_features
from estimator.model.modeldir import read_model_info
from estimator.training.checkpoint import CHECKPOINT, CheckpointMismatch
from estimator.training.config import TrainConfig, config_from_dict, resolve_config
from estimator.training.curves import read_train_log
from estimator.training.train import train
from scenes import BUNDLED_SCENE
from simtwo_bridge.cli import main

QUIET = {"progress": False, "log": lambda _: None}
# Four whole epochs per repetition (no early stop), dropout so that the resumed run must
# restore the global generator too.
RESUMED = {"repeats": 2, "max_epochs": 4, "early_stop": 100, "batch_size": 32}
VALIDATE = epochs._validate


def _config(**fields) -> TrainConfig:
    config = resolve_config("default", **{**RESUMED, **fields})
    return replace(config, head=replace(config.head, dropout=0.2))


def _in_epoch(monkeypatch, n: int, error: BaseException) -> None:
    """Raise `error` in the n-th epoch (counted over every fit) of the trainings that follow,
    at its validation: after its batches, before its curves row and checkpoint."""
    calls = {"n": 0}

    def validate(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == n:
            raise error
        return VALIDATE(*args, **kwargs)

    monkeypatch.setattr(epochs, "_validate", validate)


def _weights(result) -> list[dict[str, torch.Tensor]]:
    return [rep.heads.state_dict() for rep in result.repetitions]


def _same(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(
        x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)
        for x, y in zip(a, b, strict=True)
    )


def test_train_resolves_its_device_before_any_work(tiny: Path, tmp_path: Path) -> None:
    # CUDA asked for on a machine without it: the reason, before the dataset is even read.
    with pytest.raises(RuntimeError, match="sees no CUDA device"):
        train(tmp_path / "no-such-dataset", resolve_config("default"), device="cuda", **QUIET)
    lines: list[str] = []
    train(tiny, resolve_config("default", repeats=1, max_epochs=1), progress=False,
          log=lines.append)  # fmt: skip
    assert "; on cpu (" in lines[0]  # auto is the CPU here, and the first line says so


def test_mixed_precision_on_the_cpu_trains_in_bfloat16(tiny: Path, tmp_path: Path) -> None:
    # Features of the trunk under bfloat16 autocast (in a copy: the cache key ignores it).
    copy = tmp_path / "tiny"
    shutil.copytree(tiny, copy, ignore=shutil.ignore_patterns("features"))
    ds = open_dataset(copy)
    files = [r.file for r in ds.training_rows(None)][:12]
    config = resolve_config("default")
    backbone = training.build_backbone(config.backbone, training.weights_path(config))
    trunk = training.frozen(training.Trunk(backbone, 0))
    key = TrunkKey(config.backbone, "x" * 64, ds.info.size, 0)
    plain = np.array(trunk_features(ds, files, trunk, key, progress=False), np.float32)
    shutil.rmtree(copy / "features")
    low = np.array(trunk_features(ds, files, trunk, key, progress=False, amp=True), np.float32)
    assert low.dtype == np.float32 and np.isfinite(low).all()
    assert not np.array_equal(low, plain)  # bfloat16 ran
    # bfloat16 keeps 8 bits of mantissa through some 60 layers: 7 % off on average here.
    assert float(np.abs(low - plain).mean()) < 0.15 * float(np.abs(plain).mean())
    assert next(trunk.parameters()).dtype == torch.float32  # the trunk itself is unchanged
    # The epochs under bfloat16 autocast: they learn, and give finite poses.
    lines: list[str] = []
    fast = resolve_config("default", repeats=1, max_epochs=12, batch_size=32)
    result = train(tiny, fast, progress=False, log=lines.append, amp=True)
    assert "mixed precision bfloat16" in lines[0]
    [rep] = result.repetitions
    assert np.isfinite(rep.test_pred).all()
    assert rep.metrics.theta.mae < 45  # a constant heading is off by 90° on average
    assert rep.fits[0].history[-1]["loss"] < rep.fits[0].history[0]["loss"]
    straight = train(tiny, fast, **QUIET)
    assert not _same(_weights(result), _weights(straight))
    assert all(p.dtype == torch.float32 for p in rep.heads.parameters())


def test_a_resumed_training_ends_as_an_uninterrupted_one(
    tiny: Path, tmp_path: Path, monkeypatch
) -> None:
    config = _config()
    straight = train(tiny, config, checkpoint=tmp_path / "a.pt", **QUIET)
    # Interrupted in the third epoch of the second repetition: the checkpoint holds the
    # first repetition and two epochs of the second.
    _in_epoch(monkeypatch, 4 + 3, KeyboardInterrupt())
    ckpt = tmp_path / "b.pt"
    first = train(tiny, config, checkpoint=ckpt, curves=tmp_path / "b.csv", **QUIET)
    assert first.interrupted  # (its second repetition holds the better of two epochs)
    assert [f.interrupted for r in first.repetitions for f in r.fits] == [False, True]
    saved = torch.load(ckpt, weights_only=True)  # plain data only
    assert saved["current"]["repetition"] == 1 and saved["current"]["fit"]["epochs"] == 2
    monkeypatch.setattr(epochs, "_validate", VALIDATE)
    lines: list[str] = []
    resumed = train(tiny, config, checkpoint=ckpt, curves=tmp_path / "b.csv", progress=False,
                    log=lines.append)  # fmt: skip
    assert any("resuming at epoch 3 of repetition 2/2" in line for line in lines)
    assert not resumed.interrupted
    assert _same(_weights(resumed), _weights(straight))  # bit for bit
    for a, b in zip(resumed.repetitions, straight.repetitions, strict=True):
        assert [f.history for f in a.fits] == [f.history for f in b.fits]
        assert a.metrics == b.metrics
    rows = read_train_log(tmp_path / "b.csv")
    assert [(r["repeat"], r["epoch"]) for r in rows] == [(1, e) for e in range(1, 5)] + [
        (2, e) for e in range(1, 5)
    ]
    # Another training's checkpoint is refused, naming the file and what differs.
    with pytest.raises(CheckpointMismatch, match=r"lr 0\.001 → 0\.0005") as e:
        train(tiny, replace(config, lr=5e-4), checkpoint=ckpt, **QUIET)
    assert str(ckpt) in str(e.value)


def test_the_curves_hold_each_epoch_once_after_a_resume(
    tiny: Path, tmp_path: Path, monkeypatch
) -> None:
    # Stopped while writing the third epoch's checkpoint: its curves row is written, the
    # checkpoint still holds the second epoch.
    write, calls = training.write_checkpoint, {"n": 0}

    def stopped(*args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        write(*args)

    monkeypatch.setattr(training, "write_checkpoint", stopped)
    config = _config(repeats=1)
    log, ckpt = tmp_path / "train_log.csv", tmp_path / CHECKPOINT
    train(tiny, config, checkpoint=ckpt, curves=log, **QUIET)
    assert [r["epoch"] for r in read_train_log(log)] == [1, 2, 3]
    monkeypatch.setattr(training, "write_checkpoint", write)
    result = train(tiny, config, checkpoint=ckpt, curves=log, **QUIET)
    rows = read_train_log(log)
    assert [r["epoch"] for r in rows] == [1, 2, 3, 4]  # the third once: the resumed run's
    assert [r["epoch"] for r in result.curves] == [1, 2, 3, 4]
    elapsed = [r["elapsed_s"] for r in rows]
    assert elapsed == sorted(elapsed)


def test_the_cosine_schedule_goes_from_lr_to_min_lr(tiny: Path) -> None:
    config = resolve_config("default", repeats=1, max_epochs=5, early_stop=100, lr=1e-3,
                            min_lr=1e-5, schedule="cosine")  # fmt: skip
    [rep] = train(tiny, config, **QUIET).repetitions
    # The rate for the epoch after epoch e of N: min_lr + (lr − min_lr)(1 + cos(π e / N)) / 2.
    expected = [1e-5 + (1e-3 - 1e-5) * (1 + math.cos(math.pi * e / 5)) / 2 for e in range(1, 6)]
    assert [h["lr"] for h in rep.fits[0].history] == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ValueError, match="schedule 'linear'"):
        resolve_config("default", schedule="linear")


def test_a_model_json_without_a_schedule_still_loads() -> None:
    # The shipped model was trained before the schedule was recorded.
    info = read_model_info(BUNDLED_SCENE / "model")
    assert "schedule" not in info.training_config
    config = config_from_dict(info.training_config)
    assert config.schedule == "plateau"
    assert config_from_dict(config.to_dict()) == config


def test_the_train_command_resumes_after_a_kill(
    tiny: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    args = ["train", str(tiny), "--repeats", "1", "--epochs", "4", "--dropout", "0.2"]
    assert main([*args, "--out", str(tmp_path / "straight"), "--quiet"]) == 0
    assert not (tmp_path / "straight" / CHECKPOINT).exists()  # deleted once the model is saved
    out = tmp_path / "m"
    # A failure in the third epoch (a full disk, say): no model, the checkpoint stays.
    _in_epoch(monkeypatch, 3, OSError(28, "No space left on device"))
    assert main([*args, "--out", str(out), "--quiet"]) == 1
    assert (out / CHECKPOINT).is_file() and not (out / "model.json").exists()
    capsys.readouterr()
    # Changed options are refused: the message says what differs and what to do.
    monkeypatch.setattr(epochs, "_validate", VALIDATE)
    assert main([*args, "--out", str(out), "--lr", "5e-4"]) == 2
    err = capsys.readouterr().err
    assert "lr 0.001 → 0.0005" in err and "delete it" in err and "another --out" in err
    # The same command resumes where it stopped, and ends as the uninterrupted run.
    assert main([*args, "--out", str(out)]) == 0
    assert "resuming at epoch 3 of repetition 1/1" in capsys.readouterr().out
    assert not (out / CHECKPOINT).exists()
    a = torch.load(out / "weights.pt", weights_only=True)
    b = torch.load(tmp_path / "straight" / "weights.pt", weights_only=True)
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert [r["epoch"] for r in read_train_log(out / "train_log.csv")] == [1, 2, 3, 4]
    info = json.loads((out / "model.json").read_text())
    assert info["training"]["config"]["schedule"] == "plateau"


def test_the_model_commands_take_a_device(tiny: Path, tmp_path: Path, capsys) -> None:
    model = tmp_path / "m"
    assert main(["train", str(tiny), "--out", str(model), "--repeats", "1", "--epochs", "1",
                 "--quiet"]) == 0  # fmt: skip
    image = str(tiny / json.loads((model / "split.json").read_text())["test"][0])
    report = tmp_path / "eval"
    evaluate = ["evaluate", str(model), str(tiny), "--out", str(report), "--json", "--quiet"]
    assert main([*evaluate, "--device", "cpu"]) == 0
    assert "MAE" in (report / "report.md").read_text(encoding="utf-8")
    assert main(["predict", str(model), image, "--device", "cpu"]) == 0
    assert capsys.readouterr().out.splitlines()[-1].startswith(f"{image}\t")
    # CUDA asked for on this machine: a run-time failure that says why, for each command.
    compare = ["compare", str(tiny), "--model", str(model), "--out", str(tmp_path / "c")]
    for args in (evaluate, ["predict", str(model), image], compare):
        assert main([*args, "--device", "cuda"]) == 1, args[0]
        assert "error: --device cuda: " in capsys.readouterr().err  # (torch or onnxruntime)
    assert main(["train", str(tiny), "--out", str(model), "--device", "cuda:x"]) == 2
