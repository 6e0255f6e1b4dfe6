"""`simtwo-bridge compare`: every pose method on the same test images, as the paper's Table 1.

The protocol: the dataset's usable images are split as `train` splits them (80/10/10, seeds
`seed`, `seed + 1`, …); the first split's test part is the CNN model's own (its split.json)
when the model was trained on this dataset or another render of its poses, so that every
measured row of the first split is scored on images no method learnt from. The marker map
and the forest learn from the other 90 % of each split (they have no use for a validation
part); the analytic baseline learns nothing. CNN models cannot be retrained here: they are
scored on the first split alone.

A marker method answers only for images in which it decodes a marker that gives a plausible
pose; its metrics are over the images it answers, and the share it answers is a column of its
own. A second table scores every method on the images all of them answer.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from estimator.data.dataset import MANIFEST, Dataset, open_dataset
from estimator.data.images import load_image
from estimator.data.perturb import perturb_all, shifted_markers, standard
from estimator.evaluation.comparison_report import (
    REPORTED,
    MethodRow,
    plot_robustness,
    report_text,
    row_json,
)
from estimator.evaluation.evaluate import scored_files
from estimator.files import file_sha256
from estimator.markers.baselines import (
    MarkerBaseline,
    analytic,
    observe,
    save_baseline,
    train_baseline,
)
from estimator.markers.pnp import Sighting
from estimator.metrics import (
    heading_errors,
    jsonable,
    pose_metrics,
    position_errors,
)
from estimator.model.export import ONNX_FILE
from estimator.model.modeldir import SPLIT
from estimator.training.config import TrainConfig
from estimator.training.splits import split_indices

if TYPE_CHECKING:
    import torch

    from estimator.estimate import Estimator

SPLIT_FRACTIONS = TrainConfig.split  # as `train` splits
MARKER_ERRORS_M = (0.002, 0.005, 0.010)
ROBUST_IMAGES = 300


@dataclass
class Method:
    """A measured method: its name, how to pose images (RGB list → (N, 3), NaN rows where it
    gives none), and its size."""

    name: str
    predict: Callable[[list[np.ndarray]], np.ndarray]
    mb: float | None
    baseline: MarkerBaseline | None = None


def compare(
    dataset: str | Path,
    heldout: Sequence[str | Path],
    models: Sequence[str | Path],
    out: str | Path,
    *,
    repeats: int = 3,
    seed: int = 0,
    trees: int = 100,
    route: str | Path | None = None,
    route_driver: RouteDriver | None = None,
    robust_images: int = ROBUST_IMAGES,
    fuse_markers: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
    device: str | torch.device = "auto",
) -> dict[str, Any]:
    """Run the comparison and write comparison.md, comparison.json, robustness.png and the
    first split's baselines (analytic/, marker-map/, forest/) into `out`. Returns the JSON.
    `fuse_markers`: each CNN model is also scored fused with the analytic marker method
    (`estimator.markers.fusion`), as a method of its own. `route` is driven by `route_driver`
    (`RouteDriver`). Each CNN runs in onnxruntime on `device` (`onnx_providers`: CUDA's
    provider with onnxruntime-gpu), so its timings are those of that device."""
    import scenes
    from estimator.markers.fusion import with_markers

    if route is not None and route_driver is None:
        raise ValueError(
            "driving a route needs the Python sim: pass route_driver "
            "(simtwo-bridge's command line passes sim.route_runs.drive_for_errors)"
        )
    if fuse_markers and not models:
        raise ValueError("fusing with the markers needs a CNN model (--model)")

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ds = open_dataset(dataset)
    scene = scenes.load(ds.info.scene_path)
    attitude = ds.info.attitude
    supersample = ds.info.supersample  # the renders' samples per pixel
    size = ds.info.size
    rows = ds.training_rows(None)
    files = [r.file for r in rows]
    poses = np.array([(r.x, r.y, r.theta) for r in rows])
    log(f"{ds.folder}: {len(files)} usable images, {size[0]}×{size[1]}, robot {attitude}")
    cnns = [_load_cnn(m, scene, device) for m in models]
    paper_measured = any(est.info.preset == "paper" for _, est, _ in cnns)
    # What runs fused is the CNN's graph: the markers add nothing to its size.
    fused = (
        [(f"{n} + markers", with_markers(e, scene), mb) for n, e, mb in cnns]
        if fuse_markers
        else []
    )
    seen = observe(ds.folder, files, progress, "markers")
    tests = _test_parts(ds, files, cnns, repeats, seed)
    cnns += fused
    result_rows: dict[str, MethodRow] = {}
    first: dict[str, np.ndarray] = {}  # first split's predictions per method
    baselines: list[Method] = []  # the first split's
    for r, test in enumerate(tests):
        train = np.setdiff1d(np.arange(len(files)), test)
        split = [
            _marker_method(analytic(scene, attitude)),
            _marker_method(train_baseline("marker-map", scene, attitude, size,
                                          [seen[i] for i in train], poses[train],
                                          supersample=supersample)),
            _marker_method(train_baseline("forest", scene, attitude, size, [seen[i] for i in train],
                                          poses[train], seed=seed + r, trees=trees,
                                          supersample=supersample)),
        ]  # fmt: skip
        log(f"split {r + 1}/{len(tests)}: {len(train)} images to learn from, {len(test)} to test")
        for m in split:
            pred = m.baseline.locate_all([seen[i] for i in test], size)
            _score(result_rows, m.name, poses[test], pred)
            if r == 0:
                first[m.name] = pred
        if r == 0:
            baselines = split
    methods = list(baselines)
    images = None
    for name, est, mb in cnns:
        if images is None:
            images = _images(ds, [files[i] for i in tests[0]], progress)
        m = Method(name, est.predict_batch, mb)
        methods.append(m)
        pred = _batched(m.predict, images)
        _score(result_rows, name, poses[tests[0]], pred)
        first[name] = pred
    for m in baselines:
        b = m.baseline
        b.info["metrics"] = {"mean": _medians(poses[tests[0]], first[m.name])}
        b.info["dataset"] = {"path": str(ds.folder.resolve()),
                             "manifest_sha256": file_sha256(ds.folder / MANIFEST),
                             "sampling": ds.info.sampling}  # fmt: skip
        folder = save_baseline(out / b.method, b)
        test_files = [files[i] for i in tests[0]]
        (folder / SPLIT).write_text(json.dumps({"test": test_files}) + "\n")
        m.mb = sum(p.stat().st_size for p in folder.iterdir()) / 1e6
    timing_images = images[:20] if images is not None else _images(
        ds, [files[i] for i in tests[0][:20]], False)  # fmt: skip
    for m in methods:
        row = result_rows[m.name]
        row.ms, row.mb = _time(m.predict, timing_images), m.mb
    table_rows = [MethodRow(n, "reported", reported=v) for n, v in REPORTED.items()]
    if not paper_measured:
        table_rows.append(MethodRow("CNN, paper preset (VGG16)", "not measured",
                              note="needs VGG16's ImageNet weights: train --preset paper "
                              "--weights FILE, then --model"))  # fmt: skip
    table_rows += list(result_rows.values())
    if route is not None:
        table_rows += _route_rows(scene, route, cnns, baselines[:1], route_driver, log)
    common = _common(first, poses[tests[0]])
    held = {}
    for h in heldout:
        held[Path(h).name] = _heldout(h, methods, progress)
    # A random sample of the test part: its order is the files' (rows of the field), so the
    # first images would all lie at one end of it.
    pick = np.sort(np.random.default_rng(seed).permutation(len(tests[0]))[:robust_images])
    robust_idx = tests[0][pick]
    if images is not None:
        robust_imgs = [images[i] for i in pick]
    else:
        robust_imgs = _images(ds, [files[i] for i in robust_idx], progress)
    clean = {name: pred[pick] for name, pred in first.items()}
    robustness = _robustness(methods, robust_imgs, poses[robust_idx], clean, seed, progress)
    robustness.update(_marker_errors(baselines[0].baseline, [seen[i] for i in robust_idx],
                                     poses[robust_idx], clean[baselines[0].name], size,
                                     seed))  # fmt: skip
    content = {
        "dataset": str(ds.folder.resolve()),
        "images": len(files),
        "image_size": list(size),
        "attitude": attitude,
        "splits": [len(t) for t in tests],
        "rows": [row_json(r) for r in table_rows],
        "common": common,
        "heldout": held,
        "robustness": robustness,
    }
    content = jsonable(content)
    (out / "comparison.json").write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
    plot_robustness(robustness, out / "robustness.png")
    (out / "comparison.md").write_text(report_text(content, table_rows), encoding="utf-8")
    return content


# --- the methods ---------------------------------------------------------------------------


def _marker_method(b: MarkerBaseline) -> Method:
    return Method(b.name, b.predict_batch, None, b)  # its size is known once it is saved


def _load_cnn(
    model: str | Path, scene, device: str | torch.device
) -> tuple[str, Any, float | None]:
    from estimator.model.inference import PoseEstimator

    est = PoseEstimator.load(model, scene.content_hash, runtime="onnx", device=device)
    preset = est.info.preset
    name = f"CNN, {preset} preset ({Path(model).name})"
    # The size of what runs: the whole network's ONNX graph (weights.pt leaves out the
    # packaged backbone's tensors, so its size is not the model's).
    graph = est.loaded.folder / ONNX_FILE
    return name, est, graph.stat().st_size / 1e6 if graph.is_file() else None


def _test_parts(ds: Dataset, files: list[str], cnns, repeats: int, seed: int) -> list[np.ndarray]:
    """Test indices per split; the first is the first CNN's own when it learnt this dataset
    or another render of its poses (`scored_files`)."""
    parts = [split_indices(len(files), SPLIT_FRACTIONS, seed + r)[2] for r in range(repeats)]
    for _, est, _ in cnns[:1]:
        held, is_test = scored_files(est.loaded.folder, est.trained_on, ds, None)
        if is_test:
            names = set(held)
            parts[0] = np.array([i for i, f in enumerate(files) if f in names])
    return parts


def _score(rows: dict[str, MethodRow], name: str, true: np.ndarray, pred: np.ndarray) -> None:
    ok = np.isfinite(pred).all(axis=1)
    row = rows.setdefault(name, MethodRow(name, "measured"))
    row.answered.append(float(ok.mean()))
    if ok.any():
        row.runs.append(pose_metrics(true[ok], pred[ok]))


def _medians(true: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """The filter's noise figures (`estimator.tracking.ekf.noise_for_model`) from answered
    images."""
    ok = np.isfinite(pred).all(axis=1)
    if not ok.any():
        return {}
    t, p = true[ok], pred[ok]
    return {"p50_pos_m": float(np.median(position_errors(t, p))),
            "p50_theta_deg": float(np.median(np.abs(heading_errors(t, p))))}  # fmt: skip


def _images(ds: Dataset, files: list[str], progress: bool) -> list[np.ndarray]:
    bar = tqdm(files, desc="images", unit="image", disable=not progress, leave=False)
    return [load_image(ds.folder / f) for f in bar]


def _batched(predict: Callable, images: list[np.ndarray], batch: int = 64) -> np.ndarray:
    parts = [predict(images[i : i + batch]) for i in range(0, len(images), batch)]
    return np.concatenate(parts).reshape(-1, 3) if parts else np.zeros((0, 3))


def _time(predict: Callable, images: list[np.ndarray]) -> float:
    """Median ms per image at batch 1, from RGB (marker detection included)."""
    predict(images[:1])  # warm-up
    times = []
    for im in images:
        t0 = time.perf_counter()
        predict([im])
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1000)


def _common(first: dict[str, np.ndarray], true: np.ndarray) -> dict[str, Any]:
    """Every method on the first split's images that all of them answered."""
    ok = np.all([np.isfinite(p).all(axis=1) for p in first.values()], axis=0)
    out: dict[str, Any] = {"images": int(ok.sum()), "of": len(true), "methods": {}}
    if ok.any():
        for name, pred in first.items():
            out["methods"][name] = pose_metrics(true[ok], pred[ok]).to_dict()
    return out


def _heldout(folder: str | Path, methods: list[Method], progress: bool) -> dict[str, Any]:
    ds = open_dataset(folder)
    rows = ds.training_rows(None)
    true = np.array([(r.x, r.y, r.theta) for r in rows])
    images = _images(ds, [r.file for r in rows], progress)
    out: dict[str, Any] = {"images": len(rows), "methods": {}}
    for m in methods:
        pred = _batched(m.predict, images)
        ok = np.isfinite(pred).all(axis=1)
        out["methods"][m.name] = {
            "answered": float(ok.mean()),
            "metrics": pose_metrics(true[ok], pred[ok]).to_dict() if ok.any() else None,
        }
    return out


# --- robustness ----------------------------------------------------------------------------


def _errors(true: np.ndarray, pred: np.ndarray, clean: np.ndarray) -> dict[str, float]:
    """Share of images answered; mean position error (mm) and mean |θ error| (°) over the
    images answered both here and without the perturbation (`clean`), so that a change of
    error is not a change of which images are answered."""
    ok = np.isfinite(pred).all(axis=1)
    both = ok & np.isfinite(clean).all(axis=1)
    if not both.any():
        return {"answered": float(ok.mean()), "pos_mm": math.nan, "theta_deg": math.nan}
    t, p = true[both], pred[both]
    return {"answered": float(ok.mean()),
            "pos_mm": float(position_errors(t, p).mean() * 1000),
            "theta_deg": float(np.abs(heading_errors(t, p)).mean())}  # fmt: skip


def _robustness(
    methods: list[Method],
    images: list[np.ndarray],
    true: np.ndarray,
    clean: dict[str, np.ndarray],
    seed: int,
    progress: bool,
) -> dict[str, dict[str, dict[str, float]]]:
    """Per perturbation ("clean" first), per method: `_errors`. `clean`: each method's poses
    of the unperturbed `images`."""
    out = {"clean": {m.name: _errors(true, clean[m.name], clean[m.name]) for m in methods}}
    suite = standard()
    bar = tqdm(suite, desc="robustness", unit="perturbation", disable=not progress, leave=False)
    for p in bar:
        imgs = perturb_all(images, p, seed)
        out[p.name] = {m.name: _errors(true, _batched(m.predict, imgs), clean[m.name])
                       for m in methods}  # fmt: skip
    return out


def _marker_errors(
    b: MarkerBaseline,
    seen: list[list[Sighting]],
    true: np.ndarray,
    clean: np.ndarray,
    size: tuple[int, int],
    seed: int,
) -> dict[str, dict[str, dict[str, float]]]:
    """The analytic baseline with its marker map off by ±2, ±5, ±10 mm; `clean`: its poses
    with the exact map."""
    out = {}
    exact = b.corners
    try:
        for e in MARKER_ERRORS_M:
            b.corners = shifted_markers(exact, e, seed)
            pred = b.locate_all(seen, size)
            out[f"marker poses ±{e * 1000:g} mm"] = {b.name: _errors(true, pred, clean)}
    finally:
        b.corners = exact
    return out


# --- the route -----------------------------------------------------------------------------


@dataclass(frozen=True)
class RouteRun:
    """A route driven in a sim with an estimator behind the pose filter: the true and the
    filtered pose (x, y in m, θ in rad, SimTwo's world frame) of every control period, (N, 3)
    each, and how many of the route's waypoints were reached."""

    true: np.ndarray
    filtered: np.ndarray
    reached: int
    waypoints: int


# Drives the route file in a sim of the scene with the estimator and the pose filter. The
# estimator cannot import the sim (it sits above it): the command line passes
# `sim.route_runs.drive_for_errors`.
RouteDriver = Callable[[Any, Path, "Estimator"], RouteRun]


def _route_rows(scene, route, cnns, analytic_methods, drive: RouteDriver, log) -> list[MethodRow]:
    """Each CNN (and the analytic baseline) with the pose filter, driving `route` in the
    Python sim: the filter's errors against the true pose, every control period."""
    rows = []
    for name, est, _ in [*cnns, *((m.name, m.baseline, None) for m in analytic_methods)]:
        log(f"driving {Path(route).name} with {name} and the filter")
        run = drive(scene, Path(route), est)
        rows.append(MethodRow(f"{name} + filter, along {Path(route).name}", "measured",
                        [pose_metrics(run.true, run.filtered)], [1.0],
                        note=f"{run.reached}/{run.waypoints} waypoints; every "
                        "control period of the drive, not the test images"))  # fmt: skip
    return rows
