"""A CNN's poses fused with a marker method's where that answers and agrees with it.

Usage: python benchmarks/bench_fusion.py CNN.csv MARKERS.csv [--model MODEL_DIR]
                                         [--gate MM DEG]... [--weights POSITION HEADING]...

Both files are `simtwo-bridge evaluate`'s predictions-DATASET.csv, of a CNN model and of a
marker baseline (e.g. `analytic`) on the same dataset. A marker method answers only where
markers decode, and can be wrong where few corners are seen; the CNN always answers.
`estimator.markers.fusion.fuse_poses`: an image whose marker pose lies within the gate (position
mm, heading °) of the CNN's is the weighted mean of the two poses; every other image keeps
the CNN's pose. The weights are the markers' (position, heading): those `fusion_weights`
gives the CNN of --model (default: the bundled one), which must be the model of CNN.csv,
for each gate, then each --weights pair at the default gate. Printed: MAE and RMSE of x,
y (mm) and θ (°) over all the CNN's images, for the CNN alone (the baseline of the ratios),
for each fusion, and for the marker method and the CNN alone over the images the marker
method answered.
"""

from __future__ import annotations

import argparse
import csv
import datetime
from pathlib import Path

import numpy as np

from estimator.evaluation.report import PREDICTION_FIELDS
from estimator.markers.fusion import GATE_DEG, GATE_M, fuse_poses, fusion_weights
from estimator.metrics import PoseMetrics, pose_metrics
from estimator.model.inference import BUNDLED_MODEL
from estimator.model.modeldir import read_model_info

POSE, PRED = PREDICTION_FIELDS[1:4], PREDICTION_FIELDS[4:7]  # (x m, y m, θ rad) each


def _read(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """file → (true pose, predicted pose), (x m, y m, θ rad) each."""
    with path.open(newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows or any(k not in rows[0] for k in ("file", *POSE, *PRED)):
        raise SystemExit(f"{path}: not a predictions CSV of simtwo-bridge evaluate")
    return {r["file"]: (np.array([float(r[k]) for k in POSE]),
                        np.array([float(r[k]) for k in PRED])) for r in rows}  # fmt: skip


def fuse(
    cnn: dict[str, tuple[np.ndarray, np.ndarray]],
    markers: dict[str, tuple[np.ndarray, np.ndarray]],
    weights: tuple[float, float],
    gate_m: float,
    gate_deg: float,
) -> tuple[np.ndarray, np.ndarray, int]:
    """True and fused poses over the CNN's images, and how many were fused."""
    names = list(cnn)
    true = np.array([cnn[n][0] for n in names])
    seen = np.array([markers[n][1] if n in markers else np.full(3, np.nan) for n in names])
    pred = np.array([cnn[n][1] for n in names])
    fused, taken = fuse_poses(pred, seen, weights, gate_m, gate_deg)
    return true, fused, int(taken.sum())


def _cells(m: PoseMetrics, base: PoseMetrics | None) -> str:
    vals = [m.x.mae * 1e3, m.y.mae * 1e3, m.theta.mae, m.x.rmse * 1e3, m.y.rmse * 1e3,
            m.theta.rmse]  # fmt: skip
    out = " | ".join(f"{v:.2f}" for v in vals)
    if base is None:
        return out + " | |"
    ratio = (m.x.mae / base.x.mae, m.y.mae / base.y.mae, m.theta.mae / base.theta.mae)
    return out + " | " + " / ".join(f"{r:.2f}" for r in ratio) + " |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cnn", type=Path, help="predictions CSV of a CNN model")
    ap.add_argument("markers", type=Path, help="predictions CSV of a marker baseline")
    ap.add_argument("--gate", type=float, nargs=2, action="append", metavar=("MM", "DEG"),
                    help="agreement gate; repeat for several (default 20 5, 50 5, 100 10, "
                    "and no gate)")  # fmt: skip
    ap.add_argument("--model", type=Path, default=BUNDLED_MODEL,
                    help="the CNN's model directory, for its fusion weights")  # fmt: skip
    ap.add_argument("--weights", type=float, nargs=2, action="append", default=[],
                    metavar=("POSITION", "HEADING"),
                    help="markers' weights to try at the default gate; repeat")  # fmt: skip
    args = ap.parse_args()
    for w in args.weights:
        if not all(0 <= v <= 1 for v in w):
            ap.error(f"--weights {w[0]:g} {w[1]:g}: each expected in [0, 1]")
    cnn, markers = _read(args.cnn), _read(args.markers)
    gates = args.gate or [[20, 5], [50, 5], [100, 10], [np.inf, 180]]
    own = fusion_weights(read_model_info(args.model).metrics)
    true = np.array([t for t, _ in cnn.values()])
    base = pose_metrics(true, np.array([p for _, p in cnn.values()]))
    print(f"{datetime.date.today()}; {len(cnn)} images, {len(markers)} answered by the markers; "
          f"{args.model}'s weights {own[0]:.3f} (position), {own[1]:.3f} (heading)\n")  # fmt: skip
    print("| poses | fused | MAE x [mm] | MAE y [mm] | MAE θ [°] | RMSE x [mm] "
          "| RMSE y [mm] | RMSE θ [°] | MAE ratio to the CNN x / y / θ |")  # fmt: skip
    print("|---|--:|--:|--:|--:|--:|--:|--:|--:|")
    print(f"| CNN alone | 0 | {_cells(base, None)}")
    runs = [(own, mm, deg) for mm, deg in gates]
    runs += [(tuple(w), GATE_M * 1e3, GATE_DEG) for w in args.weights]
    for weights, mm, deg in runs:
        t, fused, taken = fuse(cnn, markers, weights, mm / 1e3, deg)
        label = "any distance" if not np.isfinite(mm) else f"within {mm:g} mm and {deg:g}°"
        print(f"| fused, weights {weights[0]:.2f} / {weights[1]:.2f}, {label} | {taken} | "
              f"{_cells(pose_metrics(t, fused), base)}")  # fmt: skip
    answered = [f for f in markers if f in cnn]
    alone = pose_metrics(np.array([markers[f][0] for f in answered]),
                         np.array([markers[f][1] for f in answered]))  # fmt: skip
    print(
        f"| markers alone, {len(answered)} images answered | {len(answered)} | "
        f"{_cells(alone, None)}"
    )
    same = pose_metrics(np.array([cnn[f][0] for f in answered]),
                        np.array([cnn[f][1] for f in answered]))  # fmt: skip
    print(f"| CNN alone, the same {len(answered)} images | 0 | {_cells(same, None)}")


if __name__ == "__main__":
    main()
