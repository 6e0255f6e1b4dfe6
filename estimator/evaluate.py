"""Evaluating a saved model on datasets: the paper's metrics, tables and plots.

On the dataset the model was trained on, only the saved model's held-out test images are
used; on any other dataset, all its usable images. Features come from the same cache as
training (keyed by the model's frozen trunk), so evaluating again costs only the heads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

import estimator.report as report
from estimator.dataset import MANIFEST, Dataset, DatasetError, open_dataset
from estimator.features import TrunkKey, file_sha256, trunk_features
from estimator.metrics import PoseMetrics, pose_metrics, summarize
from estimator.modeldir import LoadedModel, ModelError, load_model
from estimator.results import SPLIT
from estimator.train import predict_features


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


def trunk_key(loaded: LoadedModel) -> TrunkKey:
    """The feature-cache key of the model's frozen trunk, from model.json."""
    try:
        k = loaded.info["trunk_key"]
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
) -> Evaluation:
    """The model's poses on a dataset's images, against their labels."""
    ds = open_dataset(dataset)
    files, held_out = _files(loaded, ds, keep_ambiguous)
    if not files:
        raise DatasetError(f"{ds.folder}: no usable images to evaluate on")
    by_file = {r.file: r for r in ds.rows}
    true = np.array([(by_file[f].x, by_file[f].y, by_file[f].theta) for f in files])
    model = loaded.model
    feats = trunk_features(ds, files, model.trunk, trunk_key(loaded), progress=progress)
    pred = predict_features(model.heads, torch.from_numpy(np.array(feats)))
    return Evaluation(ds.folder.name, ds, files, held_out, true, pred, pose_metrics(true, pred))


def _files(loaded: LoadedModel, ds: Dataset, keep_ambiguous: bool | None) -> tuple[list[str], bool]:
    trained = loaded.info.get("dataset", {}).get("manifest_sha256")
    if trained is not None and trained == file_sha256(ds.folder / MANIFEST):
        path = loaded.folder / SPLIT
        try:
            test = json.loads(path.read_text())["test"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ModelError(
                f"{path}: unreadable ({e!r}); it names the test images of the training dataset"
            ) from e
        return [str(f) for f in test], True
    return [r.file for r in ds.training_rows(keep_ambiguous)], False


def evaluate(
    model_dir: str | Path,
    datasets: list[str | Path],
    out: str | Path | None = None,
    *,
    keep_ambiguous: bool | None = None,
    progress: bool = True,
) -> tuple[list[Evaluation], dict]:
    """Evaluate the model in `model_dir` on each dataset; write report.md, metrics.json and
    plots into `out` (default MODEL_DIR/eval-<first dataset>). Returns the evaluations and
    the metrics.json content."""
    loaded = load_model(model_dir)
    evals = [
        evaluate_dataset(loaded, d, keep_ambiguous=keep_ambiguous, progress=progress)
        for d in datasets
    ]
    out = Path(out) if out else Path(model_dir) / f"eval-{evals[0].name}"
    summaries = {e.name: summarize([e.metrics]) for e in evals}
    info = {
        "model": str(Path(model_dir).resolve()),
        "images": {e.name: len(e.files) for e in evals},
        "held out": {e.name: e.held_out for e in evals},
    }
    content = report.metrics_json(summaries, info)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(content, indent=1, allow_nan=False) + "\n")
    first = evals[0]
    report.write_report(
        out,
        f"{Path(model_dir).name} evaluated",
        summaries,
        info,
        first.true,
        first.pred,
        extra_rows={"Quantity of images": {e.name: len(e.files) for e in evals}},
    )
    return evals, content
