"""Pose-estimation metrics: the reference paper's equations (1)–(4) per pose component.

Poses are arrays of shape (N, 3) holding (x [m], y [m], theta [rad]) in the project's
conventions. Metrics of x and y are in metres, those of theta in degrees; NRMSE and R² have
no unit. For each component, with true values y_i, predictions ŷ_i and errors e_i = ŷ_i − y_i:

    MAE   = mean |e_i|                                  (1)
    RMSE  = sqrt(mean e_i²)                             (2)
    NRMSE = RMSE / (max y_i − min y_i)                  (3)
    R²    = 1 − Σ e_i² / Σ (y_i − ȳ)²                   (4)

Theta lives on a circle, so its error is always taken the short way round: e = wrap(ŷ − y) to
(−180°, 180°], and 359° against 1° is a 2° error. :func:`pose_metrics` documents how (3) and
(4) are made consistent with that.

Degenerate cases give nan rather than a warning: NRMSE when all true values of a component are
equal (zero range), R² likewise (zero variance).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from scenes.transforms import wrap_angles

COMPONENTS = ("x", "y", "theta")
METRICS = ("mae", "rmse", "nrmse", "r2")
EXTRAS = ("p50_pos_m", "p95_pos_m", "p50_theta_deg", "p95_theta_deg", "gross_frac")
# Flat metric names, as used by Summary: "x.mae", ..., "theta.r2", then the extras.
KEYS = tuple(f"{c}.{m}" for c in COMPONENTS for m in METRICS) + EXTRAS

GROSS_POS_M = 0.1  # a position error above this counts as gross
GROSS_THETA_DEG = 10.0  # so does a heading error above this (absolute)

# The project's wrap (math.remainder, exact at the ±π boundary), applied elementwise.


@dataclass(frozen=True)
class ComponentMetrics:
    """Metrics of one pose component: x, y in metres, theta in degrees; NRMSE, R² unitless."""

    mae: float
    rmse: float
    nrmse: float
    r2: float


@dataclass(frozen=True)
class PoseMetrics:
    """Metrics of one evaluation (one repetition's test set) of N poses.

    `x`, `y` in metres and `theta` in degrees (equations (1)–(4)); the extras are robust
    summaries of the error distribution, which the means hide behind a few gross errors:
    median and 95th percentile of the Euclidean position error (m) and of the absolute heading
    error (°), and `gross_frac`, the fraction of poses with position error > 0.1 m or
    |heading error| > 10°.
    """

    x: ComponentMetrics
    y: ComponentMetrics
    theta: ComponentMetrics
    n: int
    p50_pos_m: float = math.nan
    p95_pos_m: float = math.nan
    p50_theta_deg: float = math.nan
    p95_theta_deg: float = math.nan
    gross_frac: float = math.nan

    def flat(self) -> dict[str, float]:
        """Every metric under its flat name (see KEYS): {"x.mae": ..., "gross_frac": ...}."""
        out = {f"{c}.{m}": getattr(getattr(self, c), m) for c in COMPONENTS for m in METRICS}
        out.update({k: getattr(self, k) for k in EXTRAS})
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form: nested per component, nan as None."""
        return jsonable(asdict(self))


@dataclass(frozen=True)
class Summary:
    """Mean and standard deviation of every metric over repetitions of an evaluation.

    `mean` and `std` are keyed by the flat names of KEYS ("x.mae", ..., "gross_frac"), in the
    units of PoseMetrics. The std is the sample standard deviation (ddof=1) over the runs, as
    the paper's "Std. Dev." over its three executions; 0 for a single run. A metric that is nan
    in any run is nan in the summary.
    """

    runs: tuple[PoseMetrics, ...]
    mean: dict[str, float] = field(hash=False)
    std: dict[str, float] = field(hash=False)

    @property
    def repetitions(self) -> int:
        return len(self.runs)

    def stat(self, key: str) -> tuple[float, float]:
        """(mean, std) of the metric named `key` (a name of KEYS)."""
        return self.mean[key], self.std[key]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (nan as None): repetitions, test-set sizes, mean, std, runs."""
        return jsonable(
            {
                "repetitions": self.repetitions,
                "n": [r.n for r in self.runs],
                "mean": _nest(self.mean),
                "std": _nest(self.std),
                "runs": [asdict(r) for r in self.runs],
            }
        )


def wrap_degrees(a: float | np.ndarray) -> float | np.ndarray:
    """Angle(s) in degrees wrapped to (−180, 180]; a float for a scalar, else an array."""
    w = np.degrees(wrap_angles(np.radians(np.asarray(a, dtype=float))))
    return float(w) if w.ndim == 0 else w


def position_errors(true: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Euclidean position error (m) of each pose; poses (N, 3) of (x m, y m, theta rad)."""
    t, p = check_poses(true, pred)
    return np.hypot(p[:, 0] - t[:, 0], p[:, 1] - t[:, 1])


def heading_errors(true: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Signed heading error pred − true (°), wrapped to (−180, 180]; poses as position_errors."""
    t, p = check_poses(true, pred)
    return np.degrees(wrap_angles(p[:, 2] - t[:, 2]))


def pose_metrics(true: np.ndarray, pred: np.ndarray) -> PoseMetrics:
    """Equations (1)–(4) for x, y (m) and theta (°), plus the robust extras.

    `true` and `pred` are (N, 3) arrays of (x m, y m, theta rad); N = 0 or non-finite values
    raise ValueError, except a `pred` column that is NaN throughout (a component the model does
    not estimate), whose metrics are NaN.

    Theta, on the circle:
    - errors are wrapped differences (see heading_errors), so MAE and RMSE are circular;
    - R² = 1 − SS_res / SS_tot with SS_res the sum of squared wrapped errors and SS_tot the sum
      of squared wrapped deviations of the true headings from their circular mean
      atan2(mean sin θ, mean cos θ) — the circular analogue of (4). With headings spread over
      the whole turn, SS_tot/N is about 360²/12 (std ≈ 104°), which is what the paper's θ R²
      of 0.985–0.998 at RMSE 4–12° implies;
    - NRMSE divides by max − min of the true headings in degrees (wrapped to (−180, 180]), as
      (3) does on the observations. The paper's numbers imply the same: θ NRMSE 0.02 at RMSE
      6–7° and 0.033 at 11.79° both mean a range of about 350–360°.
    """
    t, p = check_poses(true, pred)
    n = len(t)
    if n == 0:
        raise ValueError("pose metrics need at least one pose")
    pos = np.hypot(p[:, 0] - t[:, 0], p[:, 1] - t[:, 1])
    th_true = np.degrees(wrap_angles(t[:, 2]))
    th_err = np.degrees(wrap_angles(p[:, 2] - t[:, 2]))
    mean_dir = math.atan2(float(np.mean(np.sin(t[:, 2]))), float(np.mean(np.cos(t[:, 2]))))
    th_dev = np.degrees(wrap_angles(t[:, 2] - mean_dir))
    abs_th = np.abs(th_err)
    return PoseMetrics(
        x=_component(t[:, 0], p[:, 0] - t[:, 0], t[:, 0] - t[:, 0].mean()),
        y=_component(t[:, 1], p[:, 1] - t[:, 1], t[:, 1] - t[:, 1].mean()),
        theta=_component(th_true, th_err, th_dev),
        n=n,
        p50_pos_m=float(np.median(pos)),
        p95_pos_m=float(np.percentile(pos, 95)),
        p50_theta_deg=float(np.median(abs_th)),
        p95_theta_deg=float(np.percentile(abs_th, 95)),
        gross_frac=float(np.mean((pos > GROSS_POS_M) | (abs_th > GROSS_THETA_DEG))),
    )


def summarize(runs: Sequence[PoseMetrics]) -> Summary:
    """Mean and sample std (ddof=1; 0 for one run) of every metric over the runs."""
    if not runs:
        raise ValueError("summarize needs at least one run")
    flats = [r.flat() for r in runs]
    mean, std = {}, {}
    for k in KEYS:
        v = np.array([f[k] for f in flats], dtype=float)
        mean[k] = float(np.mean(v))
        std[k] = float(np.std(v, ddof=1)) if len(v) >= 2 else (math.nan if np.isnan(v[0]) else 0.0)
    return Summary(runs=tuple(runs), mean=mean, std=std)


def _component(true: np.ndarray, err: np.ndarray, dev: np.ndarray) -> ComponentMetrics:
    """Equations (1)–(4) from the true values, the errors and the deviations from the mean."""
    ss_res = float(np.sum(err**2))
    rmse = math.sqrt(ss_res / len(err))
    span = float(true.max() - true.min())
    # All observations equal: range and variance are zero, (3) and (4) are undefined. Tested
    # on the values themselves, since a computed mean leaves rounding noise in the deviations.
    degenerate = span == 0.0
    ss_tot = float(np.sum(dev**2))
    return ComponentMetrics(
        mae=float(np.mean(np.abs(err))),
        rmse=rmse,
        nrmse=math.nan if degenerate else rmse / span,
        r2=math.nan if degenerate or ss_tot == 0.0 else 1.0 - ss_res / ss_tot,
    )


def check_poses(true: np.ndarray, pred: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Both pose arrays as float (N, 3), same shape, finite; else ValueError."""
    t = np.asarray(true, dtype=float)
    p = np.asarray(pred, dtype=float)
    if t.ndim != 2 or t.shape[1] != 3:
        raise ValueError(f"poses must have shape (N, 3), got {t.shape}")
    if p.shape != t.shape:
        raise ValueError(f"true and predicted poses differ in shape: {t.shape} vs {p.shape}")
    # A component a model does not estimate (a position-only model's θ) is NaN throughout;
    # its metrics come out NaN. Anything else non-finite is a mistake.
    absent = np.isnan(p).all(axis=0) if len(p) else np.zeros(3, dtype=bool)
    if not (np.isfinite(t).all() and np.isfinite(p[:, ~absent]).all()):
        raise ValueError("poses must be finite (a component not estimated may be NaN throughout)")
    return t, p


def _nest(flat: dict[str, float]) -> dict[str, Any]:
    """{"x.mae": v, "gross_frac": g} → {"x": {"mae": v}, "gross_frac": g}."""
    out: dict[str, Any] = {}
    for k, v in flat.items():
        if "." in k:
            c, m = k.split(".")
            out.setdefault(c, {})[m] = v
        else:
            out[k] = v
    return out


def jsonable(obj: Any) -> Any:
    """Plain JSON types: non-finite floats become None, numpy scalars and tuples plain."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)
