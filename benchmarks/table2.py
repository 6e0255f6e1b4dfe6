"""The paper's Table 2 from trained model directories: one column pair per model.

Usage: python benchmarks/table2.py MODEL_DIR [MODEL_DIR ...] [--names NAME ...]

Reads each model.json (the metrics of every repetition on its own test split, training times,
inference times and size) and prints the table as Markdown, columns named after the training
datasets unless --names says otherwise.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from estimator.evaluation.report import extras_table, table2
from estimator.metrics import ComponentMetrics, PoseMetrics, summarize
from estimator.model.modeldir import read_model_info


def _runs(metrics: dict) -> list[PoseMetrics]:
    runs = []
    for r in metrics["runs"]:
        parts = {c: ComponentMetrics(**{k: _f(v) for k, v in r[c].items()}) for c in "xy"}
        theta = ComponentMetrics(**{k: _f(v) for k, v in r["theta"].items()})
        extra = {k: _f(v) for k, v in r.items() if k not in ("x", "y", "theta", "n")}
        runs.append(PoseMetrics(parts["x"], parts["y"], theta, r["n"], **extra))
    return runs


def _f(v: float | None) -> float:
    return float("nan") if v is None else float(v)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+", type=Path)
    ap.add_argument("--names", nargs="*", default=None)
    args = ap.parse_args()
    names = args.names or [Path(read_model_info(m).trained_on.path).name for m in args.models]
    summaries, extra = {}, {}
    for name, folder in zip(names, args.models, strict=True):
        info = read_model_info(folder)
        summaries[name] = summarize(_runs(info.metrics))
        extra.setdefault("Quantity of images", {})[name] = info.trained_on.images_used
        times: dict[str, list[float]] = {}
        for rep in info.raw["training"]["repetitions"]:
            for m in rep["models"]:
                times.setdefault("+".join(m["targets"]), []).append(m["seconds"])
        for target, secs in times.items():
            sd = float(np.std(secs, ddof=1)) if len(secs) > 1 else 0.0
            extra.setdefault(f"Training time ({target}) [s]", {})[name] = (float(np.mean(secs)), sd)
        inf = info.raw.get("inference", {})
        extra.setdefault("Inference, network [ms]", {})[name] = inf.get("network_ms")
        extra.setdefault("Inference, with preprocessing [ms]", {})[name] = inf.get("pose_ms")
        extra.setdefault("Model size [MB]", {})[name] = inf.get("model_mb")
    print(table2(summaries, extra))
    print()
    print(extras_table(summaries))


if __name__ == "__main__":
    main()
