"""Evaluating a saved model on datasets: the paper's metrics, tables and plots.

On the dataset the model was trained on, or another render of its poses, only the saved
model's held-out test images are used; on any other dataset, all its usable images. Features
come from the same cache as training (keyed by the model's frozen trunk), so evaluating again
costs only the heads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

import estimator.evaluation.report as report
from estimator.data.dataset import DATASET_JSON, MANIFEST, Dataset, DatasetError, open_dataset
from estimator.data.sampling import spec_of
from estimator.device import resolve_device
from estimator.estimate import TrainedOn
from estimator.files import file_sha256
from estimator.markers.baselines import analytic, is_baseline, load_estimator, observe
from estimator.metrics import PoseMetrics, pose_metrics, summarize
from estimator.model.features import TrunkKey, cached_features, trunk_features
from estimator.model.modeldir import SPLIT, LoadedModel, ModelError, load_model, read_split
from estimator.options import PARTS
from estimator.training.curves import TRAIN_LOG, read_train_log
from estimator.training.epochs import predict_features

# runs_info's key for a marker baseline's share of images it gave a pose for, per dataset
ANSWERED = "answered (share of the images a marker baseline gave a pose for)"
# and for the images whose pose a fused estimate averaged with the markers'
# (`estimator.markers.fusion`)
FUSED = "fused (images whose pose was averaged with the markers', within the gate of the CNN's)"


@dataclass
class Evaluation:
    """One dataset's evaluation: which images, their true and predicted poses (m, rad)."""

    name: str
    dataset: Dataset
    files: list[str]
    held_out: bool  # the training dataset's test split rather than the whole dataset
    true: np.ndarray
    pred: np.ndarray
    metrics: PoseMetrics
    part: str | None = None  # which part of the model's split (PARTS), None for all images
    fused: int | None = None  # fused with the markers: how many images were


def trunk_key(loaded: LoadedModel) -> TrunkKey:
    """The feature-cache key of the model's frozen trunk, from model.json."""
    try:
        k = loaded.info.trunk_key
        size = (int(k["input_size"][0]), int(k["input_size"][1]))
        return TrunkKey(k["backbone"], k["weights_sha256"], size, int(k["tail_blocks"]))
    except (KeyError, TypeError) as e:
        raise ModelError(f'{loaded.folder}: model.json has no usable "trunk_key": {e!r}') from e


def evaluate_dataset(
    loaded: LoadedModel,
    dataset: str | Path,
    *,
    keep_ambiguous: bool | None = None,
    progress: bool = True,
    part: str = "test",
    fuse_markers: bool = False,
    device: str | torch.device | None = None,
) -> Evaluation:
    """The model's poses on a dataset's images, against their labels; `part` as in
    `scored_files`. `fuse_markers`: the poses the model fused with the analytic marker method
    of the dataset's scene would give, as `estimator.markers.fusion.FusedEstimator` serves them.
    `device`: where the network runs (None: where `loaded`'s model is; else it is moved
    there), the trunk in `mixed_precision`'s dtype (float16 on CUDA; `trunk_features`), the
    heads in float32."""
    if fuse_markers:  # before any work: a model fusion has no weights for is refused
        from estimator.markers.fusion import fusion_weights

        weights = fusion_weights(loaded.info.metrics)
    ds = open_dataset(dataset)
    files, held_out = scored_files(loaded.folder, loaded.info.trained_on, ds, keep_ambiguous, part)
    if not files:
        raise DatasetError(f"{ds.folder}: no usable images to evaluate on")
    by_file = {r.file: r for r in ds.rows}
    true = np.array([(by_file[f].x, by_file[f].y, by_file[f].theta) for f in files])
    model = loaded.model
    if device is not None:
        model.to(resolve_device(device))
    on = next(model.parameters()).device
    # Training cached the features of every image it could use, in manifest order: a part
    # of its split is read from that entry rather than computed again under a key of its own.
    key = trunk_key(loaded)
    feats = _from_training_cache(loaded, ds, files, key) if held_out else None
    if feats is None:
        feats = trunk_features(ds, files, model.trunk, key, progress=progress, device=on)
    pred = predict_features(model.heads, feats, progress=progress)
    fused = None
    if fuse_markers:
        pred, taken = _fused(loaded, ds, files, pred, weights, progress)
        fused = int(taken.sum())
    metrics = pose_metrics(true, pred)
    return Evaluation(ds.folder.name, ds, files, held_out and part == "test", true, pred, metrics,
                      part if held_out else None, fused)  # fmt: skip


def _fused(
    loaded: LoadedModel,
    ds: Dataset,
    files: list[str],
    pred: np.ndarray,
    weights: tuple[float, float],
    progress: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The model's poses `pred` of `files`, fused with the markers decoded in each stored image
    (`fusion.fuse_poses`, with the model's `fusion_weights`), and which fused them. The marker
    method stands the camera as the model's training renders did, as the served fused
    estimator does."""
    from estimator.markers.fusion import fuse_poses

    markers = _dataset_analytic(ds, loaded.attitude)
    size = ds.info.size
    seen = markers.locate_all(observe(ds.folder, files, progress), size)
    return fuse_poses(pred, seen, weights)


def _from_training_cache(
    loaded: LoadedModel, ds: Dataset, files: list[str], key: TrunkKey
) -> np.ndarray | None:
    """The trunk features of `files` read from the entry training cached for every image it
    could use (by the model's own ambiguity rule, in manifest order); None where that entry
    does not exist (a re-render) or lacks some of them."""
    rule = loaded.info.trained_on.keep_ambiguous
    usable = [r.file for r in ds.training_rows(rule)]
    whole = cached_features(ds, usable, key)
    at = {f: i for i, f in enumerate(usable)}
    if whole is None or not all(f in at for f in files):
        return None
    return whole[np.array([at[f] for f in files])]


def scored_files(
    folder: Path, trained: TrainedOn, ds: Dataset, keep_ambiguous: bool | None, part: str = "test"
) -> tuple[list[str], bool]:
    """The images to score a model (or baseline) directory on, and whether they are a part of
    its split rather than a whole dataset.

    By default its held-out test images: on its training dataset the ones its split.json
    names; on another render of that dataset's poses (another attitude, image size or
    samples per pixel, or an overlapping shard: `SamplingSpec.shares_poses`) those of them
    usable there, as the others may show poses it learnt; else every usable image. `trained`:
    what it learnt from (model.json's or baseline.json's ``dataset``); without a ``sampling`` spec
    (older files) only the training dataset itself is recognised. `part` (`PARTS`) picks
    the split's validation images instead (there, or on a re-render), or its training images
    (on the training dataset only: a re-render may hold poses outside the split), to see how
    closely the model fits what it learnt; ValueError where there is no such part."""
    if part not in PARTS:
        raise ValueError(f"part {part!r}: expected one of {', '.join(PARTS)}")
    manifest = trained.manifest_sha256
    own = manifest is not None and manifest == file_sha256(ds.folder / MANIFEST)
    if not own:
        try:
            theirs = spec_of(trained.sampling, f'{folder}: "dataset": "sampling"')
        except ValueError as e:
            raise ModelError(str(e)) from e
        ours = spec_of(ds.info.sampling, f'{ds.folder / DATASET_JSON}: "sampling"')
        if theirs is None or ours is None or not theirs.shares_poses(ours):
            if part != "test":
                raise ValueError(f"{ds.folder}: {folder} did not learn from these poses, so "
                                 f"there is no {part} part of its split here")  # fmt: skip
            return [r.file for r in ds.training_rows(keep_ambiguous)], False
    test, validation = read_split(folder)
    val = (validation or []) if part != "test" else []
    if part != "test" and not val:
        raise ModelError(f"{folder / SPLIT}: names no validation images (saved before it "
                         f"recorded them), so its {part} part is not known")  # fmt: skip
    if part == "train":
        if not own:
            raise ValueError(f"{ds.folder}: {folder} learnt from another render of these poses; "
                             "its training part is known on its own dataset only")  # fmt: skip
        # What it trained on: the images usable by its own rule outside the held-out parts.
        held = set(test) | set(val)
        rule = trained.keep_ambiguous
        return [r.file for r in ds.training_rows(rule) if r.file not in held], True
    # The model's own rule for ambiguous images, unless told otherwise, decides which of its
    # test (or validation) images count on another render, which may flag other ones.
    keep = trained.keep_ambiguous if keep_ambiguous is None else keep_ambiguous
    if own:
        return (test if part == "test" else val), True
    names = set(test if part == "test" else val)
    kept = [r.file for r in ds.training_rows(keep) if r.file in names]
    if not kept:
        raise DatasetError(
            f"{ds.folder}: its images show poses {folder} learnt, and none of its {part} "
            "poses: nothing here is held out to score it on"
        )
    return kept, True


def _dataset_analytic(ds: Dataset, attitude: str | None = None):
    """The analytic baseline of a dataset's scene, its camera standing as `attitude` (default:
    as the robot stands in the dataset)."""
    import scenes

    attitude = attitude or ds.info.attitude
    return analytic(scenes.load(ds.info.scene_path), attitude)


def evaluate_baseline(
    b,
    folder: str | Path,
    dataset: str | Path,
    keep_ambiguous: bool | None = None,
    progress: bool = True,
) -> tuple[Evaluation, float]:
    """A marker baseline (`estimator.markers.baselines`) on a dataset: its held-out test images
    when it learnt from that dataset or another render of its poses (`scored_files`; `simtwo-bridge
    compare` writes them), else every usable image.
    Metrics are over the images it gives a pose for; returns them and that share."""
    ds = open_dataset(dataset)
    files, held_out = scored_files(Path(folder), b.trained_on, ds, keep_ambiguous)
    by_file = {r.file: r for r in ds.rows}
    true = np.array([(by_file[f].x, by_file[f].y, by_file[f].theta) for f in files])
    size = ds.info.size
    pred = b.locate_all(observe(ds.folder, files, progress), size)
    ok = np.isfinite(pred).all(axis=1)
    if not ok.any():
        raise DatasetError(f"{ds.folder}: {b.name} gives a pose for none of {len(files)} images")
    kept = [f for f, k in zip(files, ok, strict=True) if k]
    e = Evaluation(ds.folder.name, ds, kept, held_out, true[ok], pred[ok],
                   pose_metrics(true[ok], pred[ok]), "test" if held_out else None)  # fmt: skip
    return e, float(ok.mean())


def evaluate(
    model_dir: str | Path,
    datasets: list[str | Path],
    out: str | Path | None = None,
    *,
    keep_ambiguous: bool | None = None,
    progress: bool = True,
    part: str = "test",
    fuse_markers: bool = False,
    device: str | torch.device = "auto",
) -> tuple[list[Evaluation], dict]:
    """Evaluate the model in `model_dir` on each dataset (`part` as in `scored_files`;
    `fuse_markers` as in `evaluate_dataset`), its network on `device`
    (`estimator.device.resolve_device`; marker baselines run on the CPU); write report.md,
    metrics.json, plots and each dataset's per-image poses (`report.PREDICTIONS_CSV`) into
    `out` (default MODEL_DIR/eval-<first dataset>, with -<part> appended for a part other
    than test, then -fused when fused). Returns the evaluations and the metrics.json content."""
    answered: dict[str, float] = {}
    if is_baseline(model_dir) and part != "test":
        raise ValueError(f"{model_dir}: a marker baseline is scored on test images only")
    if is_baseline(model_dir) and fuse_markers:
        raise ValueError(f"{model_dir}: fusing with the markers needs a CNN model, not a "
                         "marker baseline")  # fmt: skip
    if is_baseline(model_dir):
        evals = []
        for d in datasets:
            analytic_ = str(model_dir) == "analytic"
            b = _dataset_analytic(open_dataset(d)) if analytic_ else load_estimator(model_dir)
            e, answered[Path(d).name] = evaluate_baseline(b, model_dir, d, keep_ambiguous, progress)
            evals.append(e)
    else:
        loaded = load_model(model_dir, device)
        opts = {"keep_ambiguous": keep_ambiguous, "progress": progress, "part": part}
        evals = [evaluate_dataset(loaded, d, fuse_markers=fuse_markers, **opts) for d in datasets]
    default = Path(model_dir) if str(model_dir) != "analytic" else Path("analytic-eval")
    # a part's or a fused report beside the test one
    suffix = ("" if part == "test" else f"-{part}") + ("-fused" if fuse_markers else "")
    out = Path(out) if out else default / f"eval-{evals[0].name}{suffix}"
    summaries = {e.name: summarize([e.metrics]) for e in evals}
    info = {
        "model": str(model_dir) if str(model_dir) == "analytic" else str(Path(model_dir).resolve()),
        "images": {e.name: len(e.files) for e in evals},
        "held out": {e.name: e.held_out for e in evals},
    }
    if part != "test":
        info["part"] = {e.name: e.part or "all images" for e in evals}
    if answered:
        info[ANSWERED] = answered
    if fuse_markers:
        info[FUSED] = {e.name: e.fused for e in evals}
    content = report.metrics_json(summaries, info)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
    by_markers = {}
    for e in evals:
        by_file = {r.file: r for r in e.dataset.rows}
        markers = [by_file[f].markers for f in e.files]
        report.write_predictions(out / report.PREDICTIONS_CSV.format(e.name), e.files, e.true,
                                 e.pred, markers)  # fmt: skip
        by_markers[e.name] = (e.true, e.pred, [len(m) for m in markers])
    first = evals[0]
    report.write_report(
        out,
        f"{Path(model_dir).name}{' fused with the markers' * fuse_markers} evaluated",
        summaries,
        info,
        first.true,
        first.pred,
        extra_rows={"Quantity of images": {e.name: len(e.files) for e in evals}},
        by_markers=by_markers,
        training=_training_curves(model_dir),
    )
    return evals, content


def _training_curves(model_dir: str | Path) -> list[dict] | None:
    """The curves of the model's training (its train_log.csv), None for a model without."""
    path = Path(model_dir) / TRAIN_LOG
    return read_train_log(path) if path.is_file() else None


def evaluation_text(evals: list[Evaluation], content: dict) -> str:
    """What `evaluate` printed to the terminal: each dataset's images, then Table 1 (one
    dataset) or Table 2 (several) as text. `evals`, `content` as `evaluate` returns them."""
    summaries = {e.name: summarize([e.metrics]) for e in evals}
    answered = content["runs_info"].get(ANSWERED, {})
    lines = []
    for e in evals:
        part = {None: "usable images", "test": "held-out test images",
                "validation": "validation images", "train": "training images"}[e.part]  # fmt: skip
        if e.name in answered:
            share = answered[e.name]
            lines.append(f"{e.name}: a pose for {len(e.files)} of {round(len(e.files) / share)} "
                         f"{part} ({share:.1%}); metrics over those")  # fmt: skip
        else:
            lines.append(f"{e.name}: {len(e.files)} {'all ' * (e.part is None)}{part}")
        if e.fused is not None:
            lines.append(f"  fused: {e.fused} of them averaged with the markers' pose")
    if len(evals) == 1:
        lines.append(report.table1(summaries[evals[0].name], evals[0].name, format="text"))
    else:
        lines.append(report.table2(summaries, format="text"))
    return "\n".join(lines)
