"""The pose CNN: training both presets, the feature cache, the model directory, inference,
evaluation and ONNX export, on a tiny dataset of the bundled scene."""

from __future__ import annotations

import copy
import json
import math
import os
import pickle
import shutil
import signal
import threading
import time
from dataclasses import asdict, replace
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import torch
from helpers import SIZE, collect_square

import scenes
from estimator.data.dataset import open_dataset
from estimator.data.images import load_image
from estimator.evaluation.evaluate import evaluate, trunk_key
from estimator.evaluation.results import _dataset_info, save_training
from estimator.files import file_sha256
from estimator.model.backbones import _REGISTRY, backbone_spec
from estimator.model.features import TrunkKey, trunk_features
from estimator.model.heads import (
    HeadSpec,
    SkipHead,
    TargetCoding,
    build_head,
    widened_head,
    widens,
    with_skip,
)
from estimator.model.inference import PoseEstimator
from estimator.model.lite0 import load_efficientnet_lite0
from estimator.model.modeldir import ModelError, load_model, read_model_info
from estimator.model.vgg16 import VGG16Features
from estimator.training.config import TrainConfig, resolve_config
from estimator.training.curves import COLUMNS, read_train_log
from estimator.training.epochs import _loss, optimizer, predict_features
from estimator.training.epochs import _validate as VALIDATE  # the real one, before a test wraps it
from estimator.training.train import train
from estimator.training.warm_start import init_config
from estimator.validity import frame_markers
from scenes.markers import aruco_detector, decoded_ids
from simtwo_bridge.cli import main


@pytest.fixture(scope="module")
def other(tmp_path_factory, bundled: scenes.Scene) -> Path:
    """Off-grid poses in the same square: a second dataset."""
    return collect_square(tmp_path_factory.mktemp("other"), bundled, random=12, seed=3)


@pytest.fixture(scope="module")
def vgg_weights(tmp_path_factory) -> Path:
    """A VGG16 state_dict in torchvision's layout (random weights), as a user would supply."""
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("vgg") / "vgg16.pth"
    torch.save(VGG16Features().state_dict(), path)
    return path


def _first_losses(fit) -> tuple[float, float]:
    return fit.history[0]["loss"], min(h["loss"] for h in fit.history[1:])


def test_default_training_lowers_the_loss_and_learns_headings(trained) -> None:
    assert len(trained.repetitions) == 2
    for rep in trained.repetitions:
        [fit] = rep.fits  # one joint model for the whole pose
        assert fit.targets == ("position", "orientation")
        first, best = _first_losses(fit)
        assert best < first
        # Headings are learnt even from 64×48 px; positions within this 4 cm square need more
        # pixels than that. Over 8 evenly spread headings a constant answer is off by 90° on
        # average: half that leaves room for what a tiny model learns on any CPU.
        assert rep.metrics.theta.mae < 45
    # New random splits for each repetition, each covering every usable image once.
    a, b = trained.repetitions
    assert not np.array_equal(a.test, b.test)
    n = len(trained.files)
    assert sorted(np.concatenate([a.train, a.val, a.test])) == list(range(n))


def test_paper_preset_trains_two_separate_models(tiny: Path, vgg_weights: Path) -> None:
    config = resolve_config(
        "paper", weights=str(vgg_weights), input_size=SIZE, repeats=1, max_epochs=4
    )
    assert config.head.kind == "paper" and not config.standardize
    assert config.coding == TargetCoding((1000.0, 1000.0), "degrees")
    result = train(tiny, config, progress=False, log=lambda _: None)
    [rep] = result.repetitions
    assert [f.targets for f in rep.fits] == [("position",), ("orientation",)]
    # Its curves: a stage per model, each with the MAE of what it estimates only.
    stages = [r["stage"] for r in result.curves]
    assert stages == ["position"] * rep.fits[0].epochs + ["orientation"] * rep.fits[1].epochs
    assert all((r["val_mae_x_mm"] is None) == (r["stage"] == "orientation") for r in result.curves)
    assert all((r["val_mae_theta_deg"] is None) == (r["stage"] == "position")
               for r in result.curves)  # fmt: skip
    for fit in rep.fits:
        first, best = _first_losses(fit)
        assert best < first
    heads = rep.heads.heads
    assert set(heads) == {"position", "orientation"}
    dense = [m for m in heads["position"] if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in dense] == [4096, 4096, 1072, 2]
    dropouts = [m for m in heads["orientation"] if isinstance(m, torch.nn.Dropout)]
    assert [m.p for m in dropouts] == [0.2, 0.2, 0.2]
    assert result.trunk.backbone.features[0].weight.requires_grad is False


def test_paper_preset_without_weights_stops_with_the_reason(tiny: Path, tmp_path, capsys) -> None:
    assert main(["train", str(tiny), "--preset", "paper", "--out", str(tmp_path / "m")]) == 2
    err = capsys.readouterr().err
    assert "VGG16 ImageNet weights are not on PyPI" in err and "torchvision" in err
    assert not (tmp_path / "m").exists()


def test_train_command_for_one_target(tiny: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "pos"
    args = ["train", str(tiny), "--out", str(out), "--target", "position", "--repeats", "1"]
    assert main([*args, "--epochs", "2", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "MAE x [m]" in printed and f"wrote {out}" in printed
    info = json.loads((out / "model.json").read_text())
    assert info["network"]["targets"] == ["position"]
    assert info["training"]["repetitions"][0]["models"][0]["epochs"] == 2
    pose = PoseEstimator.load(out).predict_batch(
        [load_image(tiny / json.loads((out / "split.json").read_text())["test"][0])]
    )[0]
    assert np.isfinite(pose[:2]).all() and np.isnan(pose[2])  # no heading estimated


def test_saved_model_predicts_what_it_was_tested_with(trained, model_dir: Path, tiny: Path) -> None:
    estimator = PoseEstimator.load(model_dir)
    rep = trained.repetitions[0]
    files = [trained.files[i] for i in rep.test[:4]]
    images = [load_image(tiny / f) for f in files]
    np.testing.assert_allclose(estimator.predict_batch(images), rep.test_pred[:4], atol=2e-3)
    est = estimator.predict(images[0])
    assert (est.x, est.y) == pytest.approx(tuple(rep.test_pred[0, :2]), abs=2e-3)
    # Markers count for SimTwo's 640×480 frame: at 64×48, those decoded and those too small.
    decoded = decoded_ids(cv2.cvtColor(images[0], cv2.COLOR_RGB2GRAY), aruco_detector())
    assert est.markers == frame_markers(images[0]) >= len(decoded)
    assert est.ambiguous == (est.markers == 0)
    # A caller that counted them (a render's judge) decides.
    told = estimator.predict(images[0], markers=0)
    assert (told.markers, told.ambiguous, told.x) == (0, True, est.x)
    # A SimTwo-sized frame is shrunk to the model's input.
    big = cv2.resize(images[0], (640, 480), interpolation=cv2.INTER_NEAREST)
    assert np.isfinite(estimator.predict_batch([big])).all()
    info = json.loads((model_dir / "model.json").read_text())
    assert info["network"]["input_size"] == list(SIZE)
    assert info["inference"]["model_mb"] > 0 and info["inference"]["pose_ms"] > 0
    for name in ("report.md", "metrics.json", "pred_vs_true.png", "error_heatmap.png"):
        assert (model_dir / name).stat().st_size > 0


def test_a_model_of_another_scene_warns(model_dir: Path, caplog) -> None:
    import estimator

    trained_on = json.loads((model_dir / "model.json").read_text())["dataset"]["scene_hash"]
    with caplog.at_level("WARNING"):
        estimator.PoseEstimator.load(model_dir, scene_hash=trained_on)
        assert not caplog.records
        estimator.PoseEstimator.load(model_dir, scene_hash="0" * 64)
    assert "trained on another scene" in caplog.text


def test_decoding_keeps_headings_on_the_circle() -> None:
    theta = torch.tensor([math.pi, -math.pi + 1e-6, 3.0, -3.0, 0.0], dtype=torch.float64)
    poses = torch.stack([torch.zeros(5), torch.zeros(5), theta.float()], dim=1).double()
    for coding in (TargetCoding(angle="circle"), TargetCoding(angle="degrees")):
        back = coding.decode("orientation", coding.encode("orientation", poses))
        assert ((back > -math.pi) & (back <= math.pi)).all()
        err = torch.remainder(back - theta + math.pi, 2 * math.pi) - math.pi
        assert err.abs().max() < 1e-5


def test_standardised_positions_round_trip() -> None:
    xy = np.array([[0.1, -0.2], [0.3, 0.0], [0.2, -0.1]])
    coding = TargetCoding.standardized(xy)
    poses = torch.tensor(np.c_[xy, np.zeros(3)])
    coded = coding.encode("position", poses)
    assert coded.mean(0).abs().max() < 1e-9
    assert (coded.std(0, unbiased=False) - 1).abs().max() < 1e-9
    np.testing.assert_allclose(coding.decode("position", coded).numpy(), xy, atol=1e-12)
    # As model.json stores it.
    assert TargetCoding(**json.loads(json.dumps(asdict(coding)))) == coding


def test_each_loss_weighs_residuals_in_units_of_3_mm_and_1_degree() -> None:
    # Positions coded at 100 per metre: residuals of 1.5 mm and 6 mm are 0.5 and 2 units.
    coding = TargetCoding(position_scale=(100.0, 100.0))
    out = torch.tensor([[0.15, 0.0]])
    goal = torch.tensor([[0.0, -0.6]])
    expected = {
        "mse": (0.5**2 + 2**2) / 2,
        "huber": (0.5 * 0.5**2 + (2 - 0.5)) / 2,  # quadratic up to 1 unit, linear beyond
        "l1": (0.5 + 2) / 2,
    }
    for loss, value in expected.items():
        config = TrainConfig(loss=loss)
        got = float(_loss(config, coding, "position", out, goal))
        assert got == pytest.approx(value, rel=1e-5), loss
    # On the circle the residual is the (cos θ, sin θ) chord in degrees: for a 2° error about
    # 0.03 and 2 units, the sine part carrying the angle.
    chord = torch.tensor([[math.cos(math.radians(2)) - 1, math.sin(math.radians(2))]])
    got = float(_loss(TrainConfig(loss="l1"), coding, "orientation", chord, torch.zeros(1, 2)))
    assert got == pytest.approx(
        (1 - math.cos(math.radians(2)) + math.sin(math.radians(2))) * 180 / math.pi / 2, rel=1e-6
    )
    with pytest.raises(ValueError, match="loss 'l2'"):
        TrainConfig(loss="l2")


def test_weight_decay_shrinks_the_weight_matrices_only() -> None:
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(8, 8), torch.nn.BatchNorm1d(8))
    params = list(net.parameters())
    start = [p.detach().clone() for p in params]
    # No gradient at all: whatever moves is the decay, lr × W of the weight per step.
    opt = optimizer(params, TrainConfig(lr=0.1, weight_decay=0.5))
    for p in params:
        p.grad = torch.zeros_like(p)
    opt.step()
    weight, bias, scale, shift = (p.detach() for p in params)
    assert torch.allclose(weight, start[0] * (1 - 0.1 * 0.5))
    for p, p0 in zip((bias, scale, shift), start[1:], strict=True):
        assert torch.equal(p, p0)
    assert type(optimizer(params, TrainConfig())) is torch.optim.Adam
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=f"weight_decay {bad}: expected a finite"):
            TrainConfig(weight_decay=bad)


def test_feature_cache_is_reused_and_keyed(tiny: Path, monkeypatch) -> None:
    ds = open_dataset(tiny)
    files = [r.file for r in ds.rows[:20]]
    key = TrunkKey("efficientnet_lite0", "w" * 64, SIZE, 0)
    calls = []

    class Trunk(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            calls.append(len(x))
            return x[:, :, ::16, ::16].clone()

    first = np.array(trunk_features(ds, files, Trunk(), key, progress=False))
    assert sum(calls) == 20 + 1  # every image once, plus one to learn the shape
    calls.clear()
    again = np.array(trunk_features(ds, files, Trunk(), key, progress=False))
    assert calls == [] and np.array_equal(first, again)
    # Changing the preprocessing changes what the features are: the cache is not used.
    spec = backbone_spec("efficientnet_lite0")
    monkeypatch.setitem(_REGISTRY, "efficientnet_lite0", replace(spec, preprocessing="other"))
    trunk_features(ds, files, Trunk(), key, progress=False)
    assert sum(calls) == 21
    monkeypatch.undo()
    # So does another order of the images, or other weights.
    calls.clear()
    trunk_features(ds, files[::-1], Trunk(), key, progress=False)
    trunk_features(ds, files, Trunk(), replace(key, weights_sha256="v" * 64), progress=False)
    assert sum(calls) == 42


def test_two_runs_on_one_dataset_share_one_extraction(tiny: Path) -> None:
    ds = open_dataset(tiny)
    files = [r.file for r in ds.rows[:16]]
    key = TrunkKey("efficientnet_lite0", "s" * 64, SIZE, 0)
    calls = []
    started = threading.Event()

    class SlowTrunk(torch.nn.Module):
        def forward(self, x: torch.Tensor) -> torch.Tensor:
            started.set()
            calls.append(len(x))
            time.sleep(0.05)
            return x.mean(dim=(2, 3), keepdim=True)

    results = []
    first = threading.Thread(
        target=lambda: results.append(trunk_features(ds, files, SlowTrunk(), key, progress=False))
    )
    first.start()
    started.wait()
    second = np.array(trunk_features(ds, files, SlowTrunk(), key, progress=False))
    first.join()
    assert sum(calls) == 1 + 16  # one extraction; the second run waited and read it
    np.testing.assert_array_equal(np.array(results[0]), second)


def test_interrupted_extraction_resumes(tiny: Path) -> None:
    ds = open_dataset(tiny)
    files = [r.file for r in ds.rows[:40]]
    key = TrunkKey("efficientnet_lite0", "r" * 64, SIZE, 0)
    seen = []

    class Trunk(torch.nn.Module):
        def __init__(self, fail_after: int | None) -> None:
            super().__init__()
            self.fail_after = fail_after

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            seen.append(len(x))
            if self.fail_after is not None and len(seen) > self.fail_after:
                raise KeyboardInterrupt
            return x.mean(dim=(2, 3), keepdim=True)

    with pytest.raises(KeyboardInterrupt):
        trunk_features(ds, files, Trunk(fail_after=3), key, progress=False)
    seen.clear()
    resumed = np.array(trunk_features(ds, files, Trunk(None), key, progress=False))
    assert sum(seen) == 1 + 40 - 16  # the shape probe, then what was not yet written
    fresh = np.array(
        trunk_features(ds, files, Trunk(None), replace(key, tail_blocks=9), progress=False)
    )
    np.testing.assert_array_equal(resumed, fresh)


def test_evaluate_uses_the_held_out_images_of_the_training_set(
    model_dir: Path, tiny: Path, other: Path, trained, capsys
) -> None:
    evals, content = evaluate(model_dir, [tiny, other], model_dir / "ev", progress=False)
    held, full = evals
    assert held.held_out and len(held.files) == len(trained.repetitions[0].test)
    np.testing.assert_allclose(held.pred, trained.repetitions[0].test_pred, atol=1e-5)
    assert not full.held_out and len(full.files) == len(open_dataset(other).training_rows())
    assert set(content["summaries"]) == {tiny.name, other.name}
    report = (model_dir / "ev" / "report.md").read_text()
    assert "Std. Dev." in report
    # The model's training curves (its train_log.csv), drawn beside the report.
    assert "![Training curves](training.png)" in report
    assert (model_dir / "ev" / "training.png").read_bytes()[:4] == b"\x89PNG"
    # Per-image poses: the scored images in order, their predictions, and their markers.
    lines = (model_dir / "ev" / f"predictions-{other.name}.csv").read_text().splitlines()
    rows = [ln.split(",") for ln in lines[1:]]
    assert [r[0] for r in rows] == full.files
    np.testing.assert_allclose([[float(v) for v in r[4:7]] for r in rows], full.pred, rtol=1e-6)
    by_file = {r.file: r for r in open_dataset(other).rows}
    assert [r[9] for r in rows] == [";".join(map(str, by_file[f].markers)) for f in full.files]
    assert (model_dir / "ev" / f"predictions-{tiny.name}.csv").is_file()
    assert main(["evaluate", str(model_dir), str(tiny), "--json", "--quiet"]) == 0
    printed = json.loads(capsys.readouterr().out)
    mae = printed["summaries"][tiny.name]["mean"]["x"]["mae"]
    assert mae == pytest.approx(held.metrics.x.mae)


def test_evaluate_scores_any_part_of_the_split_from_the_training_cache(
    model_dir: Path, tiny: Path, other: Path, trained, capsys
) -> None:
    rep = trained.repetitions[0]
    cache = tiny / "features"
    before = sorted(p.name for p in cache.iterdir())
    for part, indices in (("train", rep.train), ("validation", rep.val), ("test", rep.test)):
        [e], content = evaluate(model_dir, [tiny], model_dir / f"ev-{part}", progress=False,
                                part=part)  # fmt: skip
        assert sorted(e.files) == sorted(trained.files[i] for i in indices), part
        assert e.part == part and e.held_out == (part == "test")
        assert content["runs_info"].get("part", {tiny.name: "test"})[tiny.name] == part
    # What training cached serves every part: no entry of their own.
    assert sorted(p.name for p in cache.iterdir()) == before
    # The training part's poses are the model's own on those images: it fits them closer
    # than the test part's (on this tiny set, by far).
    [fit], _ = evaluate(model_dir, [tiny], model_dir / "ev-fit", progress=False, part="train")
    order = [trained.files.index(f) for f in fit.files]
    feats = trunk_features(trained.dataset, trained.files, trained.trunk, trained.key,
                           progress=False)  # fmt: skip
    expected = predict_features(load_model(model_dir).model.heads, feats[order], progress=False)
    np.testing.assert_allclose(fit.pred, expected, atol=1e-6)
    assert fit.metrics.x.mae < rep.metrics.x.mae
    assert main(["evaluate", str(model_dir), str(tiny), "--part", "train", "--quiet"]) == 0
    assert f"{tiny.name}: {len(rep.train)} training images" in capsys.readouterr().out
    assert (model_dir / f"eval-{tiny.name}-train" / "report.md").is_file()  # beside the test's
    # Another dataset has no such part: a failure at run time (it takes reading the model).
    assert main(["evaluate", str(model_dir), str(other), "--part", "train", "--quiet"]) == 1
    assert "no train part of its split here" in capsys.readouterr().err


def test_evaluate_knows_a_training_part_only_where_the_model_trained(
    model_dir: Path, tiny: Path, bundled: scenes.Scene, tmp_path_factory, tmp_path
) -> None:
    from estimator.evaluation.evaluate import scored_files

    # A re-render of the training poses holds the validation images, but may hold poses
    # outside the split (another shard, other ambiguity flags): no training part there.
    again = collect_square(tmp_path_factory.mktemp("again2"), bundled, supersample=2,
                           grid=0.01, rotations=8)  # fmt: skip
    info = read_model_info(model_dir).trained_on
    files, in_split = scored_files(model_dir, info, open_dataset(again), None, "validation")
    val = json.loads((model_dir / "split.json").read_text())["validation"]
    assert in_split and files and set(files) <= set(val)
    with pytest.raises(ValueError, match="its training part is known on its own dataset only"):
        scored_files(model_dir, info, open_dataset(again), None, "train")
    # A split.json saved before validation images were recorded: neither part is known.
    old = tmp_path / "old"
    shutil.copytree(model_dir, old)
    split = json.loads((old / "split.json").read_text())
    (old / "split.json").write_text(json.dumps({"test": split["test"]}))
    for part in ("validation", "train"):
        with pytest.raises(ModelError, match=f"names no validation images.*its {part} part"):
            scored_files(old, info, open_dataset(tiny), None, part)


def test_evaluate_scores_a_re_render_of_the_training_poses_on_their_test_part(
    model_dir: Path, tiny: Path, bundled: scenes.Scene, tmp_path_factory
) -> None:
    from estimator.data.dataset import DatasetError

    # The training grid at 2 × 2 samples per pixel: other images of the same poses, same names.
    folder = tmp_path_factory.mktemp("again")
    again = collect_square(folder, bundled, supersample=2, grid=0.01, rotations=8)
    assert file_sha256(again / "manifest.csv") != file_sha256(tiny / "manifest.csv")
    test = set(json.loads((model_dir / "split.json").read_text())["test"])
    usable = [r.file for r in open_dataset(again).training_rows()]
    [e], _ = evaluate(model_dir, [again], None, progress=False)
    assert e.held_out and e.files == [f for f in usable if f in test] and e.files
    # Its rows without the test poses: every image shows a pose the model learnt.
    lines = (again / "manifest.csv").read_text().splitlines()
    kept = [ln for ln in lines[1:] if ln.split(",")[1] not in test]
    (again / "manifest.csv").write_text("\n".join([lines[0], *kept]) + "\n")
    with pytest.raises(DatasetError, match="none of its test poses"):
        evaluate(model_dir, [again], None, progress=False)


def test_evaluate_knows_which_renders_may_show_poses_the_model_learnt(
    model_dir: Path, tiny: Path, tmp_path: Path
) -> None:
    from estimator.evaluation.evaluate import scored_files

    usable = [r.file for r in open_dataset(tiny).training_rows()]
    test = json.loads((model_dir / "split.json").read_text())["test"]
    sampling = json.loads((model_dir / "model.json").read_text())["dataset"]["sampling"]
    ds = open_dataset(tiny)
    fake = replace(ds, info=replace(ds.info, sampling={**sampling, "shard": [2, 2]}))

    def scored(**dataset):  # a model of another manifest whose dataset fields are `dataset`
        folder = _model_copy(model_dir, tmp_path / str(len(list(tmp_path.iterdir()))), **dataset)
        return scored_files(folder, read_model_info(folder).trained_on, fake, None)

    # Shard 2/2 of its grid shows none of the poses of a model of shard 1/2, all of shard 2/4's.
    assert scored(manifest_sha256="0" * 64, sampling={**sampling, "shard": [1, 2]}) == (
        usable, False)  # fmt: skip
    files, held = scored(manifest_sha256="0" * 64, sampling={**sampling, "shard": [2, 4]})
    assert held and set(files) == set(test) & set(usable)
    # A model saved before model.json recorded its sampling: known by its manifest alone.
    assert scored(manifest_sha256="0" * 64, sampling=None) == (usable, False)
    with pytest.raises(ModelError, match='"dataset": "sampling" is not a readable sampling'):
        scored(manifest_sha256="0" * 64, sampling={"grid": 0.01})


def test_a_dataset_with_bad_samples_per_pixel_is_refused(tiny: Path, tmp_path: Path) -> None:
    from estimator.data.dataset import DatasetError

    bad = tmp_path / "bad"
    shutil.copytree(tiny, bad, ignore=shutil.ignore_patterns("features"))
    info = json.loads((bad / "dataset.json").read_text())
    (bad / "dataset.json").write_text(json.dumps({**info, "supersample": 1.5}))
    with pytest.raises(DatasetError, match=r'dataset\.json: "supersample": supersample must be'):
        open_dataset(bad)


def test_shards_share_poses_where_their_indices_meet() -> None:
    from estimator.data.sampling import SamplingSpec

    base = SamplingSpec(region=(0.0, 0.0, 1.0, 1.0), grid=0.01, rotations=4, random=0, seed=0)
    meet = {((1, 2), (2, 2)): False, ((1, 2), (1, 4)): True, ((2, 4), (1, 2)): False,
            ((1, 3), (1, 2)): True, ((3, 6), (1, 4)): True, ((2, 6), (1, 4)): False}  # fmt: skip
    for (a, b), shared in meet.items():
        assert replace(base, shard=a).shares_poses(replace(base, shard=b)) is shared, (a, b)
    assert base.shares_poses(replace(base, shard=(3, 5)))
    assert not base.shares_poses(replace(base, grid=0.02))


def test_poses_from_the_feature_cache_are_read_in_batches(model_dir: Path, tiny: Path) -> None:
    loaded = load_model(model_dir)
    ds = open_dataset(tiny)
    files = [r.file for r in ds.training_rows()[:10]]
    feats = trunk_features(ds, files, loaded.model.trunk, trunk_key(loaded), progress=False)
    assert isinstance(feats, np.ndarray) and not feats.flags.writeable  # the cache's map
    whole = predict_features(loaded.model.heads, torch.from_numpy(np.array(feats)))
    batched = predict_features(loaded.model.heads, feats, batch=3)  # 3 + 3 + 3 + 1
    assert batched.shape == (10, 3)
    np.testing.assert_allclose(batched, whole, atol=1e-6)


def test_predict_command_prints_poses(model_dir: Path, tiny: Path, capsys) -> None:
    row = open_dataset(tiny).training_rows()[0]
    assert main(["predict", str(model_dir), str(tiny / row.file), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"image", "x", "y", "theta", "markers", "ambiguous"}
    assert -math.pi < out["theta"] <= math.pi


def test_predict_reports_each_bad_image_and_goes_on(
    model_dir: Path, tiny: Path, tmp_path: Path, capfd
) -> None:
    good = tiny / open_dataset(tiny).training_rows()[0].file
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(good.read_bytes()[:100])  # a PNG cut short
    missing = tmp_path / "missing.png"
    images = [str(good), str(corrupt), str(missing)]
    capfd.readouterr()
    assert main(["predict", str(model_dir), *images, "--json"]) == 1
    out, err = capfd.readouterr()  # what reached the terminal, OpenCV's own lines included
    lines = [json.loads(line) for line in out.splitlines()]
    assert [line["image"] for line in lines] == images  # one line per image, in order
    assert set(lines[0]) == {"image", "x", "y", "theta", "markers", "ambiguous"}
    assert set(lines[1]) == set(lines[2]) == {"image", "error"}
    assert "not a readable image" in lines[1]["error"] and str(corrupt) in lines[1]["error"]
    assert "No such file" in lines[2]["error"] and str(missing) in lines[2]["error"]
    assert "WARN" not in err and "libpng" not in err
    # In text: the poses on stdout, an error naming each bad file on stderr.
    assert main(["predict", str(model_dir), *images]) == 1
    out, err = capfd.readouterr()
    assert len(out.splitlines()) == 2 and out.splitlines()[1].startswith(f"{good}\t")
    errors = err.splitlines()
    assert len(errors) == 2 and str(corrupt) in errors[0] and str(missing) in errors[1]
    assert "WARN" not in err and "libpng" not in err


def test_train_json_and_its_curves(tiny: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "m"
    args = ["train", str(tiny), "--out", str(out), "--repeats", "2", "--epochs", "3", "--json"]
    assert main(args) == 0
    printed = json.loads(capsys.readouterr().out)  # nothing but the JSON on stdout
    assert printed["model_dir"] == str(out.resolve())
    metrics = json.loads((out / "metrics.json").read_text())
    assert {k: v for k, v in printed.items() if k != "model_dir"} == metrics
    # train_log.csv: a row per epoch of every repetition, the columns docs/estimator.md names.
    log = out / "train_log.csv"
    assert tuple(log.read_text().splitlines()[0].split(",")) == COLUMNS
    docs = (Path(__file__).parents[1] / "docs" / "estimator.md").read_text()
    assert all(f"`{column}`" in docs for column in COLUMNS)
    rows = read_train_log(log)
    reps = json.loads((out / "model.json").read_text())["training"]["repetitions"]
    histories = [(i + 1, h) for i, rep in enumerate(reps) for m in rep["models"]
                 for h in m["history"]]  # fmt: skip
    assert [(r["repeat"], r["epoch"]) for r in rows] == [(i, h["epoch"]) for i, h in histories]
    assert {r["stage"] for r in rows} == {"position+orientation"}
    for row, (_, h) in zip(rows, histories, strict=True):
        # The monitor early stopping watches: mean position MAE (mm) plus heading MAE (°).
        watched = (row["val_mae_x_mm"] + row["val_mae_y_mm"]) / 2 + row["val_mae_theta_deg"]
        assert watched == pytest.approx(h["val_mae"], rel=1e-4)
        assert row["train_loss"] == pytest.approx(h["loss"], rel=1e-4)
        assert row["lr"] == pytest.approx(h["lr"], rel=1e-4) and row["val_loss"] > 0
    elapsed = [r["elapsed_s"] for r in rows]
    assert elapsed == sorted(elapsed) and elapsed[0] > 0
    assert (out / "training.png").read_bytes()[:4] == b"\x89PNG"
    assert "![Training curves](training.png)" in (out / "report.md").read_text()


def test_onnx_gives_the_same_poses_as_pytorch(model_dir: Path, tiny: Path, tmp_path) -> None:
    import onnxruntime as ort

    path = tmp_path / "pose.onnx"
    assert main(["export", str(model_dir), "--onnx", str(path)]) == 0
    estimator = PoseEstimator.load(model_dir)
    rows = open_dataset(tiny).training_rows()[:3]
    images = np.stack([load_image(tiny / r.file) for r in rows]).astype(np.float32)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    [onnx_pose] = session.run(None, {"rgb": images})
    torch_pose = estimator.predict_batch(list(images.astype(np.uint8)))
    np.testing.assert_allclose(onnx_pose[:, :2], torch_pose[:, :2], atol=1e-4)
    dtheta = np.remainder(onnx_pose[:, 2] - torch_pose[:, 2] + np.pi, 2 * np.pi) - np.pi
    assert np.abs(dtheta).max() < 1e-4
    meta = session.get_modelmeta().custom_metadata_map
    assert json.loads(meta["simtwo_bridge.input_size"]) == list(SIZE)


def test_onnx_runtime_estimates_as_pytorch_and_caches_its_graph(
    model_dir: Path, tiny: Path, tmp_path: Path
) -> None:
    import onnx

    folder = tmp_path / "m"
    folder.mkdir()
    for name in ("weights.pt", "model.json"):
        (folder / name).write_bytes((model_dir / name).read_bytes())
    rows = open_dataset(tiny).training_rows()[:4]
    images = [load_image(tiny / r.file) for r in rows]
    fast = PoseEstimator.load(folder, runtime="onnx")
    graph = folder / "model.onnx"
    props = {p.key: p.value for p in onnx.load(graph).metadata_props}
    assert props["simtwo_bridge.weights_sha256"] == file_sha256(folder / "weights.pt")
    expected = PoseEstimator.load(folder).predict_batch(images)
    got = fast.predict_batch(images)
    np.testing.assert_allclose(got[:, :2], expected[:, :2], atol=1e-4)
    assert np.abs(np.remainder(got[:, 2] - expected[:, 2] + np.pi, 2 * np.pi) - np.pi).max() < 1e-4
    assert fast.predict(images[0]).markers == PoseEstimator.load(folder).predict(images[0]).markers
    made = graph.stat().st_mtime_ns
    PoseEstimator.load(folder, runtime="onnx")
    assert graph.stat().st_mtime_ns == made  # reused
    graph.write_bytes(b"not a graph")
    again = PoseEstimator.load(folder, runtime="onnx")  # made again, not an error
    np.testing.assert_allclose(again.predict_batch(images), got, atol=1e-6)
    with pytest.raises(ValueError, match="unknown runtime 'tflite'"):
        PoseEstimator.load(folder, runtime="tflite")


def test_fine_tuning_trains_the_last_blocks_only(tiny: Path, tmp_path) -> None:
    config = resolve_config("default", tail_blocks=1, repeats=1, max_epochs=3)
    result = train(tiny, config, progress=False, log=lambda _: None)
    rep = result.repetitions[0]
    tail = rep.heads.tail.blocks[0]
    before = result.trunk.backbone._blocks[-1]
    changed = any(
        not torch.equal(a, b) for a, b in zip(tail.parameters(), before.parameters(), strict=True)
    )
    assert changed
    out = save_training(result, tmp_path / "ft", progress=False)
    loaded = PoseEstimator.load(out)
    image = load_image(tiny / result.files[rep.test[0]])
    np.testing.assert_allclose(loaded.predict_batch([image])[0], rep.test_pred[0], atol=2e-3)


def test_augmented_copies_are_cached_apart_and_trained_on(tiny: Path, monkeypatch) -> None:
    import estimator.data.perturb
    import estimator.training.train as training
    from estimator.model.features import CACHE_DIR

    def entries() -> dict[str, dict]:
        return {p.stem: json.loads(p.read_text()) for p in (tiny / CACHE_DIR).glob("*.json")}

    before = entries()
    config = resolve_config("default", augment=2, repeats=1, max_epochs=2)
    result = train(tiny, config, progress=False, log=lambda _: None)
    new = {name: m for name, m in entries().items() if name not in before}
    copies = {m["key"]["augment"]["copy"]: name for name, m in new.items() if "augment" in m["key"]}
    assert sorted(copies) == [0, 1]
    assert all(m["complete"] and m["count"] == len(result.files) for m in new.values())
    a, b = (np.load(tiny / CACHE_DIR / f"{copies[c]}.npy") for c in (0, 1))
    assert not np.array_equal(a, b)  # two different copies

    # The clean features are the entry a run without --augment uses; training again reads
    # the copies back instead of computing them, and trains on each image and its copies.
    def no_augment(*args, **kwargs):
        raise AssertionError("a cached copy was perturbed again")

    monkeypatch.setattr(estimator.data.perturb, "augment", no_augment)
    trained_on = []
    real_fit = training.fit

    def fit(heads, targets, feats, poses, train_idx, *args, **kwargs):
        trained_on.append((len(feats), np.asarray(train_idx)))
        return real_fit(heads, targets, feats, poses, train_idx, *args, **kwargs)

    monkeypatch.setattr(training, "fit", fit)
    again = train(tiny, config, progress=False, log=lambda _: None)
    assert entries().keys() == {**before, **new}.keys()
    [(rows, idx)] = trained_on
    n = len(again.files)
    assert rows == 3 * n
    tr = again.repetitions[0].train
    assert np.array_equal(np.sort(idx), np.sort(np.concatenate([tr, tr + n, tr + 2 * n])))


def test_a_warm_start_goes_on_from_its_model(tiny: Path, tmp_path, capsys) -> None:
    config = resolve_config("default", tail_blocks=1, repeats=1, max_epochs=6)
    first = save_training(train(tiny, config, progress=False, log=lambda _: None),
                          tmp_path / "first", progress=False)  # fmt: skip
    base = ["train", str(tiny), "--init", str(first), "--repeats", "1", "--quiet"]
    # One epoch at a negligible learning rate: the model is where the first one left it.
    assert main([*base, "--epochs", "1", "--lr", "1e-12", "--out", str(tmp_path / "warm")]) == 0
    info = {n: json.loads((tmp_path / n / "model.json").read_text()) for n in ("first", "warm")}
    assert info["warm"]["training"]["config"]["init"] == str(first)
    assert info["warm"]["network"] == info["first"]["network"]  # same coding, same architecture
    # The first model's test images stay out of the warm start's training, and its
    # validation images, which it did not learn either, choose the warm start's epoch.
    split = {n: json.loads((tmp_path / n / "split.json").read_text()) for n in info}
    for part in ("test", "validation"):
        assert split["first"][part] and sorted(split["warm"][part]) == sorted(split["first"][part])
    [ended] = info["first"]["training"]["repetitions"][0]["models"]
    [warm] = info["warm"]["training"]["repetitions"][0]["models"]
    left_at = ended["history"][ended["best_epoch"] - 1]["val_mae"]
    # Not worse, within the drift of the heads' batch-norm statistics (a few updates on this
    # tiny set, so they still move, and by how much varies with the number of threads).
    assert warm["history"][0]["val_mae"] < 1.3 * left_at
    # A fresh start from random heads is far from there after one epoch.
    fresh = train(tiny, replace(config, max_epochs=1, lr=1e-12), progress=False, log=lambda _: None)
    assert fresh.repetitions[0].fits[0].history[0]["val_mae"] > 2 * left_at
    capsys.readouterr()
    # The architecture is the model's: another one is refused before any work.
    assert main([*base, "--finetune", "0", "--out", str(tmp_path / "bad")]) == 2
    assert "tail_blocks 0 differs from the 1 of" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_warm_start_may_change_its_regularisation(
    tiny: Path, model_dir: Path, tmp_path, capsys, monkeypatch
) -> None:
    import estimator.training.epochs as training

    base = ["train", str(tiny), "--init", str(model_dir), "--repeats", "1", "--quiet",
            "--epochs", "1", "--lr", "1e-12"]  # fmt: skip
    decays = []
    real_optimizer = training.optimizer

    def optimizer(params, config):
        decays.append(config.weight_decay)
        return real_optimizer(params, config)

    monkeypatch.setattr(training, "optimizer", optimizer)
    losses = {}
    for p, decay in ((0.0, 0.0), (0.5, 1e-3)):
        out = tmp_path / f"p{p}"
        args = ["--dropout", str(p), "--weight-decay", str(decay), "--out", str(out)]
        assert main([*base, *args]) == 0
        recorded = json.loads((out / "model.json").read_text())["training"]
        config = recorded["config"]
        assert (config["head"]["dropout"], config["weight_decay"]) == (p, decay)
        [fit] = recorded["repetitions"][0]["models"]
        losses[p] = fit["history"][0]["loss"]
        dropouts = [m for m in load_model(out).model.heads.modules()
                    if isinstance(m, torch.nn.Dropout)]  # fmt: skip
        assert dropouts and all(m.p == p for m in dropouts)
    assert decays == [0.0, 1e-3]  # what trained them
    # The same weights, barely moved (nor decayed, at this rate): only dropping half the
    # head's inputs raises the loss.
    assert losses[0.5] > 1.5 * losses[0.0]
    head = init_config(model_dir).head
    assert init_config(model_dir, head=replace(head, dropout=0.3)).head.dropout == 0.3
    capsys.readouterr()
    assert main([*base, "--dropout", "1", "--out", str(tmp_path / "bad")]) == 2
    assert "dropout 1.0: expected a probability in [0, 1)" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_warm_start_may_fine_tune_more_blocks(tiny: Path, tmp_path) -> None:
    config = resolve_config("default", tail_blocks=1, repeats=1, max_epochs=4)
    first = save_training(train(tiny, config, progress=False, log=lambda _: None),
                          tmp_path / "first", progress=False)  # fmt: skip
    out = tmp_path / "deeper"
    args = ["--finetune", "2", "--epochs", "1", "--lr", "1e-12", "--out", str(out)]
    assert main(["train", str(tiny), "--init", str(first), "--repeats", "1", "--quiet", *args]) == 0
    one, two = (load_model(d).model for d in (first, out))
    assert json.loads((out / "model.json").read_text())["network"]["tail_blocks"] == 2
    # The added block is the backbone's ImageNet one, in front of the first model's tail.
    trunk_block = one.trunk.backbone._blocks[-2].state_dict()
    for name, tensor in two.heads.tail.blocks[0].state_dict().items():
        assert torch.allclose(tensor, trunk_block[name], atol=1e-9), name
    learnt = one.heads.tail.blocks[0].state_dict()
    for name, tensor in two.heads.tail.blocks[1].state_dict().items():
        assert torch.allclose(tensor, learnt[name], atol=1e-9), name
    # So the deeper model starts where the first one ended.
    tested = json.loads((first / "split.json").read_text())["test"]
    rgb = torch.from_numpy(np.stack([load_image(tiny / f) for f in tested]))
    with torch.inference_mode():
        a, b = one(rgb.float()), two(rgb.float())
    assert torch.allclose(a[:, :2], b[:, :2], atol=0.01)  # m, within the heads' batch-norm drift


@pytest.mark.parametrize("kind", ["spatial", "pooled"])
def test_a_widened_head_computes_what_it_did(kind: str) -> None:
    torch.manual_seed(0)
    old, new = HeadSpec(kind, reduce=4, hidden=8), HeadSpec(kind, reduce=6, hidden=20)
    head = build_head(old, (5, 3, 2), 4)
    x = torch.randn(16, 5, 3, 2)
    head.train()
    head(x)  # batch-norm running statistics that are not the defaults
    grown = widened_head(head, old, new, (5, 3, 2))
    assert grown[-1].weight.shape == (4, 20)
    for mode in ("eval", "train"):  # running statistics, then the batch's
        getattr(head, mode)(), getattr(grown, mode)()
        with torch.no_grad():
            torch.testing.assert_close(grown(x), head(x), rtol=1e-5, atol=1e-6)
    # The added units are live: their outgoing weights get gradients at once, and once those
    # have moved off zero, so do their incoming ones.
    opt = torch.optim.SGD(grown.parameters(), lr=0.1)
    grown(x).square().sum().backward()
    assert grown[-1].weight.grad[:, 8:].abs().sum() > 0
    opt.step()
    opt.zero_grad()
    grown(x).square().sum().backward()
    first = next(m for m in grown if isinstance(m, torch.nn.Linear))
    assert first.weight.grad[8:].abs().sum() > 0


def test_which_heads_widen() -> None:
    base = HeadSpec("spatial", reduce=64, hidden=256)
    assert widens(base, replace(base, hidden=512)) and widens(base, replace(base, reduce=128))
    assert widens(base, replace(base, reduce=128, dropout=0.2))
    assert not widens(base, base)  # nothing to grow
    assert not widens(base, replace(base, reduce=32, hidden=512))  # narrower somewhere
    assert not widens(base, replace(base, kind="pooled", hidden=512))
    assert not widens(HeadSpec("paper"), HeadSpec("paper", hidden=512))
    pooled = HeadSpec("pooled", hidden=256)
    assert widens(pooled, replace(pooled, hidden=300)) and not widens(
        pooled, replace(pooled, reduce=9)
    )
    with pytest.raises(ValueError, match="is not a wider"):
        widened_head(build_head(base, (5, 3, 2), 4), base, base, (5, 3, 2))
    with pytest.raises(ValueError, match="hidden 0: expected whole numbers"):
        HeadSpec(hidden=0)


def test_a_warm_start_may_widen_its_head(tiny: Path, model_dir: Path, tmp_path, capsys) -> None:
    out = tmp_path / "wider"
    base = ["train", str(tiny), "--init", str(model_dir), "--repeats", "1", "--quiet",
            "--epochs", "1", "--lr", "1e-12"]  # fmt: skip
    assert main([*base, "--reduce", "80", "--hidden", "300", "--out", str(out)]) == 0
    head = json.loads((out / "model.json").read_text())["network"]["head"]
    assert (head["reduce"], head["hidden"]) == (80, 300)
    one, two = (load_model(d).model for d in (model_dir, out))
    tested = json.loads((model_dir / "split.json").read_text())["test"]
    rgb = torch.from_numpy(np.stack([load_image(tiny / f) for f in tested])).float()
    with torch.inference_mode():
        a, b = one(rgb), two(rgb)
    assert torch.allclose(a[:, :2], b[:, :2], atol=0.01)  # m, within the heads' batch-norm drift
    capsys.readouterr()
    assert main([*base, "--hidden", "100", "--out", str(tmp_path / "bad")]) == 2
    assert "differs from the" in capsys.readouterr().err and not (tmp_path / "bad").exists()
    # A size the head has no use for is refused, not ignored.
    fresh = ["train", str(tiny), "--quiet", "--out", str(tmp_path / "bad")]
    assert main([*fresh, "--head", "pooled", "--reduce", "32"]) == 2
    assert "only the spatial head reduces channels, not pooled" in capsys.readouterr().err
    assert main([*fresh, "--head", "paper", "--hidden", "512"]) == 2
    assert "the paper's head has fixed layers" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def test_a_head_given_skip_computes_what_it_did() -> None:
    torch.manual_seed(0)
    old, new = HeadSpec("spatial", reduce=4, hidden=8), HeadSpec("spatial", reduce=4, hidden=8,
                                                                  skip=3)  # fmt: skip
    head = build_head(old, (5, 2, 2), 4)
    x, side = torch.randn(16, 5, 2, 2), torch.randn(16, 7, 4, 3)
    head.train()
    head(x)  # batch-norm running statistics that are not the defaults
    grown = with_skip(head, new, (5, 2, 2), (7, 4, 3))
    assert isinstance(grown, SkipHead) and grown.mlp[1].in_features == 4 * 4 + 3 * 12
    for mode in ("eval", "train"):
        getattr(head, mode)(), getattr(grown, mode)()
        with torch.no_grad():
            torch.testing.assert_close(grown(x, side), head(x), rtol=1e-5, atol=1e-6)
    # The stride-16 map's columns are live: they get gradients from the first step.
    grown(x, side).square().sum().backward()
    assert grown.mlp[1].weight.grad[:, 16:].abs().sum() > 0
    with pytest.raises(ValueError, match="only the spatial head takes the stride-16 map"):
        HeadSpec("pooled", skip=8)
    with pytest.raises(ValueError, match="needs the stride-16 map's shape"):
        build_head(new, (5, 2, 2), 4)
    assert not widens(new, replace(new, hidden=16))


def test_a_model_with_skip_trains_saves_and_exports(tiny: Path, tmp_path, capsys) -> None:
    import onnxruntime as ort

    out = tmp_path / "skip"
    args = ["train", str(tiny), "--repeats", "1", "--quiet", "--epochs", "3", "--skip", "4"]
    assert main([*args, "--out", str(out)]) == 0
    net = json.loads((out / "model.json").read_text())["network"]
    # The trunk ends at the stride-16 map (64×48 px: 4×3 cells), the frozen blocks after it
    # are the tail's.
    assert net["tail_blocks"] == 5 and net["skip_shape"] == [112, 3, 4]
    assert net["head"]["skip"] == 4 and net["feature_shape"] == [1280, 2, 2]
    # The cache holds the stride-16 map and, for training, what the frozen blocks after it give.
    cached = [json.loads(p.read_text()) for p in (tiny / "features").glob("*.json")]
    assert {5, 0} <= {c["key"]["tail_blocks"] for c in cached if c["complete"]}
    # Frozen blocks are the package's: only the heads are stored.
    state = torch.load(out / "weights.pt", weights_only=True)
    assert state and all(k.startswith("heads.heads.") for k in state)
    assert any(".side." in k for k in state)
    estimator = PoseEstimator.load(out)
    rows = open_dataset(tiny).training_rows()[:3]
    images = np.stack([load_image(tiny / r.file) for r in rows]).astype(np.float32)
    torch_pose = estimator.predict_batch(list(images.astype(np.uint8)))
    assert np.isfinite(torch_pose).all()
    onnx_file = tmp_path / "skip.onnx"
    assert main(["export", str(out), "--onnx", str(onnx_file)]) == 0
    session = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"])
    [onnx_pose] = session.run(None, {"rgb": images})
    np.testing.assert_allclose(onnx_pose[:, :2], torch_pose[:, :2], atol=1e-4)
    capsys.readouterr()
    bad = ["train", str(tiny), "--quiet", "--out", str(tmp_path / "bad")]
    assert main([*bad, "--skip", "4", "--head", "pooled"]) == 2
    assert "only the spatial head takes the stride-16 map" in capsys.readouterr().err
    assert main([*bad, "--skip", "4", "--finetune", "6"]) == 2
    assert "fine-tune at most that many" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


@pytest.mark.parametrize("trained", [0, 1])
def test_with_skip_the_frozen_blocks_output_is_cached_and_trains_as_they_would(
    tiny: Path, trained: int
) -> None:
    from estimator.model.backbones import preprocess
    from estimator.model.network import Trunk, frozen
    from estimator.training.epochs import fit
    from estimator.training.train import _check_frozen_front, fresh_heads

    backbone = load_efficientnet_lite0()
    rows = open_dataset(tiny).training_rows()
    rgb = np.stack([load_image(tiny / r.file) for r in rows])
    poses = np.array([(r.x, r.y, r.theta) for r in rows])
    with torch.inference_mode():
        x = preprocess("efficientnet_lite0", rgb)
        side = frozen(Trunk(backbone, 5))(x).clone()  # the stride-16 map
        ahead = frozen(Trunk(backbone, trained))(x).clone()  # the trained blocks' input
    config = TrainConfig(head=HeadSpec(skip=4), tail_blocks=trained, max_epochs=2, repeats=1)
    tr, va = np.arange(0, len(rows), 2), np.arange(1, len(rows), 2)
    torch.manual_seed(0)
    heads = fresh_heads(config, backbone, tuple(side.shape[1:]), poses[tr, :2])
    _check_frozen_front(heads.tail, backbone, trained)
    assert len(heads.tail.blocks) == 5
    with torch.inference_mode():
        torch.testing.assert_close(heads(side, (trained, ahead)), heads(side), atol=1e-4,
                                   rtol=0)  # fmt: skip
    # An epoch on the cached input moves the weights as one through the frozen blocks does.
    poses_after = []
    for tail_feats in (None, ahead):
        h = copy.deepcopy(heads)
        torch.manual_seed(1)
        fit(h, config.targets, side, poses, tr, va, config, progress=False,
            tail_feats=tail_feats)  # fmt: skip
        poses_after.append(predict_features(h, side))
    assert np.abs(poses_after[0] - predict_features(heads, side)).max() > 1e-3  # it trained
    np.testing.assert_allclose(poses_after[1], poses_after[0], atol=1e-4)  # m, rad
    # Cached features of the backbone fit the tail only if its frozen blocks are the backbone's.
    with torch.no_grad():
        next(heads.tail.blocks[0].parameters()).add_(1.0)
    with pytest.raises(AssertionError, match="not the backbone's"):
        _check_frozen_front(heads.tail, backbone, trained)


def test_a_warm_start_may_add_skip(tiny: Path, tmp_path) -> None:
    first, out = tmp_path / "ft1", tmp_path / "ft1-skip"
    base = ["train", str(tiny), "--repeats", "1", "--quiet", "--epochs", "2"]
    assert main([*base, "--finetune", "1", "--out", str(first)]) == 0
    assert main([*base, "--init", str(first), "--skip", "4", "--lr", "1e-12", "--out",
                 str(out)]) == 0  # fmt: skip
    info = json.loads((out / "model.json").read_text())
    assert info["network"]["tail_blocks"] == 5 and info["training"]["config"]["tail_blocks"] == 1
    one, two = (load_model(d).model for d in (first, out))
    # The blocks between the stride-16 map and the trained one are the backbone's, frozen;
    # the trained block is the first model's.
    package = load_efficientnet_lite0()
    for i, block in enumerate(list(two.heads.tail.blocks)[:4]):
        for name, tensor in block.state_dict().items():
            assert torch.equal(tensor, package._blocks[11 + i].state_dict()[name]), name
    learnt = one.heads.tail.blocks[0].state_dict()
    for name, tensor in two.heads.tail.blocks[4].state_dict().items():
        assert torch.allclose(tensor, learnt[name], atol=1e-9), name
    # So the model with skip starts where the first one ended.
    tested = json.loads((first / "split.json").read_text())["test"]
    rgb = torch.from_numpy(np.stack([load_image(tiny / f) for f in tested])).float()
    with torch.inference_mode():
        a, b = one(rgb), two(rgb)
    assert torch.allclose(a[:, :2], b[:, :2], atol=0.01)  # m, within the heads' batch-norm drift


def test_a_warm_start_on_another_grid_does_not_trust_file_names(
    tiny: Path, model_dir: Path, tmp_path
) -> None:
    from estimator.training.warm_start import held_out

    files = [r.file for r in open_dataset(tiny).training_rows()]
    logged: list[str] = []
    same = held_out(str(model_dir), open_dataset(tiny), files, logged.append)
    split = json.loads((model_dir / "split.json").read_text())
    assert same is not None and sorted(np.array(files)[same.test]) == sorted(split["test"])
    assert sorted(np.array(files)[same.validation]) == sorted(split["validation"])
    # A model saved before split.json named its validation images: a random validation part.
    old = tmp_path / "old"
    shutil.copytree(model_dir, old)
    (old / "split.json").write_text(json.dumps({"test": split["test"]}))
    assert held_out(str(old), open_dataset(tiny), files, logged.append).validation is None
    assert "a random validation part" in logged[-1]
    # The same file names on a grid of another spacing are other poses.
    other = tmp_path / "other"
    shutil.copytree(tiny, other, ignore=shutil.ignore_patterns("features"))
    info = json.loads((other / "dataset.json").read_text())
    info["sampling"]["grid"] *= 2
    (other / "dataset.json").write_text(json.dumps(info))
    assert held_out(str(model_dir), open_dataset(other), files, logged.append) is None
    assert "another sampling" in logged[-1]
    # A shard of the same grid keeps its names, and so its poses.
    info["sampling"]["grid"] /= 2
    info["sampling"]["shard"] = [1, 2]
    (other / "dataset.json").write_text(json.dumps(info))
    shard = held_out(str(model_dir), open_dataset(other), files, logged.append)
    assert shard is not None and np.array_equal(shard.test, same.test)


def test_weights_hold_only_what_training_changed(model_dir: Path, trained) -> None:
    from estimator.model.lite0 import packaged_lite0_path

    info = json.loads((model_dir / "model.json").read_text())
    base = info["weights"]["base"]
    assert base["sha256"] == file_sha256(packaged_lite0_path())
    # The frozen backbone's tensors come from the package: only the heads are stored.
    state = torch.load(model_dir / "weights.pt", weights_only=True)
    assert state and all(k.startswith("heads.") for k in state)
    assert info["weights"]["stored"] == len(state) < info["weights"]["total"]
    assert (model_dir / "weights.pt").stat().st_size < 0.1 * packaged_lite0_path().stat().st_size
    full = load_model(model_dir).model.state_dict()
    assert len(full) == info["weights"]["total"]


# model.json sections of the wrong type, each made by one edit of a good model.json
MODEL_JSON_DAMAGE = {
    "weights-null": lambda info: info.update(weights=None),
    "dataset-list": lambda info: info.update(dataset=[]),
    "base-text": lambda info: info["weights"].update(base="efficientnet"),
    "input_size": lambda info: info["network"].pop("input_size"),
    "input_size-zero": lambda info: info["network"].update(input_size=[0, 48]),
    "supersample-half": lambda info: info["dataset"].update(supersample=0.5),
}


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("weights", "not a readable state_dict"),
        ("pickle", "not a readable state_dict"),
        ("json", "not readable as JSON"),
        ("kind", "not a simtwo-bridge pose model"),
        ("shape", "does not fit"),
        ("missing", "missing"),
        ("base", "the installed one differs"),
        ("weights-null", '"weights" is not an object'),
        ("dataset-list", '"dataset" is not an object'),
        ("base-text", '"base" is not an object'),
        ("input_size", '"input_size" must be'),
        ("input_size-zero", '"input_size" must be'),
        ("supersample-half", '"supersample": supersample must be a whole number'),
    ],
)
def test_corrupt_or_foreign_model_files_are_refused(
    model_dir: Path, tmp_path: Path, damage: str, message: str
) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    for f in ("model.json", "weights.pt"):
        (bad / f).write_bytes((model_dir / f).read_bytes())
    info = json.loads((bad / "model.json").read_text())
    if damage == "weights":
        (bad / "weights.pt").write_bytes(b"\x00garbage" * 10)
    elif damage == "pickle":
        (bad / "weights.pt").write_bytes(pickle.dumps(Path("/etc/passwd")))
    elif damage == "json":
        (bad / "model.json").write_text("{ not json")
    elif damage == "kind":
        (bad / "model.json").write_text(json.dumps({**info, "kind": "something else"}))
    elif damage == "shape":
        info["network"]["head"]["hidden"] = 7
        (bad / "model.json").write_text(json.dumps(info))
    elif damage == "base":  # trained on other packaged ImageNet weights than those installed
        info["weights"]["base"]["sha256"] = "0" * 64
        (bad / "model.json").write_text(json.dumps(info))
    elif damage in MODEL_JSON_DAMAGE:
        MODEL_JSON_DAMAGE[damage](info)
        (bad / "model.json").write_text(json.dumps(info))
    else:
        (bad / "weights.pt").unlink()
    with pytest.raises(ModelError, match=message) as e:
        load_model(bad)
    assert str(bad) in str(e.value)


def test_the_model_knows_how_the_robot_stood_in_its_renders(model_dir: Path, tmp_path, bundled):
    from bridge.handler import PoseService

    estimator = PoseEstimator.load(model_dir)
    assert estimator.attitude == "rest"  # `collect`'s default, recorded in model.json
    service = PoseService(estimator, bundled)
    try:
        assert service.world.attitude == "rest"  # the bridge renders as the training did
    finally:
        service.close()
    # A model from before the attitude was recorded was trained on robots as placed.
    old = _model_copy(model_dir, tmp_path / "old", attitude=None, supersample=None)
    assert PoseEstimator.load(old).attitude == "placed"
    assert PoseEstimator.load(old).supersample == 1


def _model_copy(model_dir: Path, out: Path, **dataset) -> Path:
    """A copy of a model directory whose model.json `dataset` fields are `dataset`'s
    (None: left out, as in models from before the field)."""
    out.mkdir()
    for f in model_dir.iterdir():
        if f.is_file():
            (out / f.name).write_bytes(f.read_bytes())
    info = json.loads((out / "model.json").read_text())
    for k, v in dataset.items():
        if v is None:
            del info["dataset"][k]
        else:
            info["dataset"][k] = v
    (out / "model.json").write_text(json.dumps(info))
    return out


def test_the_bridge_renders_with_the_training_samples_per_pixel(model_dir, tiny, tmp_path, bundled):
    from bridge.handler import PoseService

    assert PoseEstimator.load(model_dir).supersample == 1  # `collect`'s default, recorded
    estimator = PoseEstimator.load(_model_copy(model_dir, tmp_path / "ss", supersample=2))
    assert estimator.supersample == 2
    # What model.json records is the training dataset's.
    data = tmp_path / "data"
    shutil.copytree(tiny, data, ignore=shutil.ignore_patterns("features"))
    ds_info = json.loads((tiny / "dataset.json").read_text()) | {"supersample": 3}
    (data / "dataset.json").write_text(json.dumps(ds_info))
    result = SimpleNamespace(dataset=open_dataset(data), files=[], config=TrainConfig())
    assert _dataset_info(result)["supersample"] == 3
    service = PoseService(estimator, bundled)
    try:
        assert service.world.supersample == 2
    finally:
        service.close()


def _in_epoch(monkeypatch, n: int, action) -> None:
    """Call `action` during the n-th epoch of the trainings that follow (counted over every
    model and repetition), as a Ctrl-C or a `kill` would come."""
    import estimator.training.epochs as training

    calls = {"n": 0}

    def validate(*args):
        calls["n"] += 1
        if calls["n"] == n:
            action()
        return VALIDATE(*args)

    monkeypatch.setattr(training, "_validate", validate)


def _ctrl_c() -> None:
    raise KeyboardInterrupt


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_a_background_training_as_ctrl_c_does(
    tiny: Path, tmp_path: Path, monkeypatch, signum: int
) -> None:
    _in_epoch(monkeypatch, 3, lambda: os.kill(os.getpid(), signum))  # `kill` from a shell
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell starts `cmd &`
    try:
        out = tmp_path / "m"
        assert main(["train", str(tiny), "--out", str(out), "--epochs", "8", "--quiet"]) == 130
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # restored
    finally:
        signal.signal(signal.SIGINT, before)
    [rep] = json.loads((out / "model.json").read_text())["training"]["repetitions"]
    assert rep["models"][0]["interrupted"] and rep["models"][0]["epochs"] == 2


def test_an_interrupted_training_keeps_its_best_epoch(
    tiny: Path, tmp_path: Path, monkeypatch, capsys
) -> None:
    # Ctrl-C in the third epoch of the first repetition: two whole epochs, the best one kept.
    _in_epoch(monkeypatch, 3, _ctrl_c)
    out = tmp_path / "m"
    args = ["train", str(tiny), "--out", str(out), "--repeats", "2", "--epochs", "8", "--quiet"]
    assert main(args) == 130
    assert "interrupted" in capsys.readouterr().err
    info = json.loads((out / "model.json").read_text())
    assert info["training"]["interrupted"]
    [rep] = info["training"]["repetitions"]  # the second repetition never started
    [fit] = rep["models"]
    assert fit["interrupted"] and fit["epochs"] == 2 and fit["best_epoch"] in (1, 2)
    assert [r["epoch"] for r in read_train_log(out / "train_log.csv")] == [1, 2]  # its curves
    test = json.loads((out / "split.json").read_text())["test"]
    pose = PoseEstimator.load(out).predict_batch([load_image(tiny / test[0])])[0]
    assert np.isfinite(pose).all()
    # Ctrl-C before one whole epoch: nothing to keep, and nothing is written.
    _in_epoch(monkeypatch, 1, _ctrl_c)
    assert main([*args[:3], str(tmp_path / "none"), *args[4:]]) == 130
    assert not (tmp_path / "none").exists()
    # Two models per repetition (position, then orientation), interrupted in the second
    # repetition's position model: that repetition has no orientation model, so it is left
    # out; the first, whole, is kept.
    config = resolve_config("default", joint=False, repeats=2, max_epochs=3)
    epochs = config.max_epochs * len(config.targets)  # per repetition
    _in_epoch(monkeypatch, epochs + 2, _ctrl_c)
    result = train(tiny, config, progress=False, log=lambda _: None)
    [kept] = result.repetitions
    assert result.interrupted and [f.interrupted for f in kept.fits] == [False, False]
