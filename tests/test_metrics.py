"""Pose metrics against hand-computed values: equations (1)–(4), the circle, summaries."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from estimator.metrics import (
    KEYS,
    ComponentMetrics,
    PoseMetrics,
    heading_errors,
    pose_metrics,
    position_errors,
    summarize,
    wrap_degrees,
)
from scenes.transforms import wrap_angle


def _poses(x, y, theta_deg) -> np.ndarray:
    return np.column_stack([x, y, np.radians(theta_deg)]).astype(float)


def test_position_metrics_by_hand() -> None:
    # x errors 1, −1, 2 mm on true x 0, 0.1, 0.2 m; y errors 0, 3, −4 mm on true y 1, 1, 2 m.
    true = _poses([0.0, 0.1, 0.2], [1.0, 1.0, 2.0], [0.0, 90.0, -90.0])
    pred = _poses([0.001, 0.099, 0.202], [1.0, 1.003, 1.996], [0.0, 90.0, -90.0])
    m = pose_metrics(true, pred)
    assert m.n == 3
    assert m.x.mae == pytest.approx(4 / 3 * 1e-3)
    assert m.x.rmse == pytest.approx(math.sqrt(2) * 1e-3)
    assert m.x.nrmse == pytest.approx(math.sqrt(2) * 1e-3 / 0.2)
    # SS_res = 6e-6 m², SS_tot = 0.1² + 0 + 0.1² = 0.02 m².
    assert m.x.r2 == pytest.approx(1 - 6e-6 / 0.02)
    assert m.y.mae == pytest.approx(7 / 3 * 1e-3)
    assert m.y.rmse == pytest.approx(math.sqrt(25 / 3) * 1e-3)
    assert m.y.nrmse == pytest.approx(math.sqrt(25 / 3) * 1e-3 / 1.0)
    # ȳ = 4/3: SS_tot = 1/9 + 1/9 + 4/9 = 2/3 m²; SS_res = 25e-6 m².
    assert m.y.r2 == pytest.approx(1 - 25e-6 / (2 / 3))
    assert m.theta.mae == pytest.approx(0.0, abs=1e-12)
    assert m.theta.r2 == pytest.approx(1.0)


def test_perfect_predictions() -> None:
    rng = np.random.default_rng(1)
    true = _poses(rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(-180, 180, 50))
    m = pose_metrics(true, true.copy())
    for c in (m.x, m.y, m.theta):
        assert c.mae == 0.0
        assert c.rmse == 0.0
        assert c.nrmse == 0.0
        assert c.r2 == 1.0
    assert m.gross_frac == 0.0
    assert m.p95_pos_m == 0.0


@pytest.mark.parametrize(
    ("true_deg", "pred_deg", "error_deg"),
    [
        (179.0, -179.0, 2.0),
        (-179.0, 179.0, -2.0),
        (-179.5, 179.5, -1.0),
        (179.5, -179.5, 1.0),
        (1.0, 359.0, -2.0),
        (359.0, 1.0, 2.0),
        (0.0, 180.0, 180.0),
        (0.0, -180.0, 180.0),  # (−180, 180]: a half turn is +180
        (10.0, 10.0 + 720.0, 0.0),
    ],
)
def test_heading_error_on_the_circle(true_deg: float, pred_deg: float, error_deg: float) -> None:
    true = _poses([0.0], [0.0], [true_deg])
    pred = _poses([0.0], [0.0], [pred_deg])
    assert heading_errors(true, pred)[0] == pytest.approx(error_deg, abs=1e-9)
    assert pose_metrics(true, pred).theta.mae == pytest.approx(abs(error_deg), abs=1e-9)


def test_theta_metrics_across_the_half_turn() -> None:
    # True headings 170°, −170°, 180°: circular mean 180°, deviations −10°, +10°, 0° → SS_tot
    # = 200 deg². Errors +2°, −1°, +3° (two of them cross ±180°) → SS_res = 14 deg².
    true = _poses([0, 0.1, 0.2], [0, 0.1, 0.2], [170.0, -170.0, 180.0])
    pred = _poses([0, 0.1, 0.2], [0, 0.1, 0.2], [172.0, -171.0, -177.0])
    m = pose_metrics(true, pred).theta
    assert m.mae == pytest.approx(2.0)
    assert m.rmse == pytest.approx(math.sqrt(14 / 3))
    # Range of the true headings in (−180, 180]: 180 − (−170) = 350°.
    assert m.nrmse == pytest.approx(math.sqrt(14 / 3) / 350)
    assert m.r2 == pytest.approx(1 - 14 / 200)


def test_nrmse_with_a_known_range() -> None:
    # x from −0.5 to 1.5 m (range 2 m), every error 10 mm: RMSE 0.01 m, NRMSE 0.005.
    x = np.array([-0.5, 0.0, 1.5, 1.0])
    true = _poses(x, x, [0.0, 90.0, -90.0, 45.0])
    pred = _poses(x + 0.01, x - 0.01, [0.0, 90.0, -90.0, 45.0])
    m = pose_metrics(true, pred)
    assert m.x.rmse == pytest.approx(0.01)
    assert m.x.nrmse == pytest.approx(0.005)
    assert m.y.nrmse == pytest.approx(0.005)
    assert m.theta.nrmse == 0.0


def test_extras_by_hand() -> None:
    # Position errors 0, 0.01, 0.02, 0.2 m; heading errors 0, 1, −20, 0°: two gross poses.
    true = _poses([0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0])
    pred = _poses([0, 0.01, 0, 0.2], [0, 0, 0.02, 0], [0, 1, -20, 0])
    assert position_errors(true, pred) == pytest.approx([0, 0.01, 0.02, 0.2])
    m = pose_metrics(true, pred)
    assert m.p50_pos_m == pytest.approx(0.015)
    # numpy's linear percentile: 95 % of the way along 3 gaps → between 0.02 and 0.2 at 0.85.
    assert m.p95_pos_m == pytest.approx(0.02 + 0.85 * 0.18)
    assert m.p50_theta_deg == pytest.approx(0.5)
    assert m.p95_theta_deg == pytest.approx(1 + 0.85 * 19)
    assert m.gross_frac == pytest.approx(0.5)


def test_degenerate_cases_give_nan() -> None:
    # One pose: no range, no variance. All x equal: NRMSE and R² of x are nan, y is fine.
    one = pose_metrics(_poses([0.3], [0.2], [10.0]), _poses([0.31], [0.2], [12.0]))
    assert one.x.mae == pytest.approx(0.01)
    assert one.theta.rmse == pytest.approx(2.0)
    for c in (one.x, one.y, one.theta):
        assert math.isnan(c.nrmse)
        assert math.isnan(c.r2)
    # 0.1 three times: its computed mean differs from 0.1 in the last bit; still nan.
    same_x = pose_metrics(
        _poses([0.1, 0.1, 0.1], [0.0, 0.5, 1.0], [0, 0, 0]),
        _poses([0.1, 0.2, 0.1], [0.0, 0.5, 1.0], [0, 0, 0]),
    )
    assert math.isnan(same_x.x.nrmse)
    assert math.isnan(same_x.x.r2)
    assert same_x.y.r2 == 1.0


def test_invalid_input() -> None:
    empty = np.zeros((0, 3))
    with pytest.raises(ValueError, match="at least one"):
        pose_metrics(empty, empty)
    with pytest.raises(ValueError, match="shape"):
        pose_metrics(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="differ"):
        pose_metrics(np.zeros((2, 3)), np.zeros((3, 3)))
    bad = np.zeros((2, 3))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        pose_metrics(np.zeros((2, 3)), bad)
    assert position_errors(empty, empty).shape == (0,)


def test_wrap_degrees_matches_wrap_angle() -> None:
    assert wrap_degrees(359.0) == pytest.approx(-1.0)
    assert wrap_degrees(180.0) == 180.0
    assert wrap_degrees(-180.0) == 180.0
    a = np.array([-540.0, -181.0, -180.0, -1.0, 0.0, 179.0, 180.0, 181.0, 720.0])
    w = wrap_degrees(a)
    assert isinstance(w, np.ndarray)
    assert w == pytest.approx([180.0, 179.0, 180.0, -1.0, 0.0, 179.0, 180.0, -179.0, 0.0])
    assert ((w > -180) & (w <= 180)).all()
    for v in a:
        assert wrap_degrees(float(v)) == pytest.approx(math.degrees(wrap_angle(math.radians(v))))


def _run(x_mae: float, theta_r2: float, gross: float) -> PoseMetrics:
    c = ComponentMetrics(mae=x_mae, rmse=2 * x_mae, nrmse=0.01, r2=0.99)
    t = ComponentMetrics(mae=1.0, rmse=2.0, nrmse=0.005, r2=theta_r2)
    return PoseMetrics(
        x=c,
        y=c,
        theta=t,
        n=10,
        p50_pos_m=0.001,
        p95_pos_m=0.004,
        p50_theta_deg=0.5,
        p95_theta_deg=3.0,
        gross_frac=gross,
    )


def test_summarize_three_runs_by_hand() -> None:
    s = summarize([_run(0.001, 0.97, 0.0), _run(0.002, 0.98, 0.1), _run(0.006, 0.99, 0.2)])
    assert s.repetitions == 3
    assert set(s.mean) == set(KEYS) == set(s.std)
    # Mean 0.003; deviations −0.002, −0.001, 0.003 → sample variance 14e-6 / 2 = 7e-6.
    assert s.stat("x.mae") == pytest.approx((0.003, math.sqrt(7e-6)))
    assert s.stat("x.rmse") == pytest.approx((0.006, 2 * math.sqrt(7e-6)))
    assert s.stat("theta.r2") == pytest.approx((0.98, 0.01))
    assert s.stat("gross_frac") == pytest.approx((0.1, 0.1))
    assert s.stat("theta.mae") == (1.0, 0.0)
    assert s.stat("p95_pos_m") == pytest.approx((0.004, 0.0))


def test_summarize_one_run_and_nan() -> None:
    one = summarize([_run(0.001, 0.97, 0.0)])
    assert one.stat("x.mae") == (0.001, 0.0)
    with_nan = summarize([_run(0.001, math.nan, 0.0), _run(0.003, 0.9, 0.0)])
    assert math.isnan(with_nan.mean["theta.r2"])
    assert math.isnan(with_nan.std["theta.r2"])
    assert with_nan.stat("x.mae") == pytest.approx((0.002, math.sqrt(2e-6)))
    lone_nan = summarize([_run(0.001, math.nan, 0.0)])
    assert math.isnan(lone_nan.std["theta.r2"])
    with pytest.raises(ValueError, match="at least one"):
        summarize([])


def test_json_forms() -> None:
    s = summarize([_run(0.001, math.nan, 0.0), _run(0.003, 0.9, 0.0)])
    d = s.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["repetitions"] == 2
    assert back["n"] == [10, 10]
    assert back["mean"]["x"]["mae"] == pytest.approx(0.002)
    assert back["mean"]["theta"]["r2"] is None
    assert back["std"]["gross_frac"] == 0.0
    assert back["runs"][0]["theta"]["r2"] is None
    assert back["runs"][1]["x"] == {"mae": 0.003, "rmse": 0.006, "nrmse": 0.01, "r2": 0.99}
    m = pose_metrics(_poses([0.3], [0.2], [10.0]), _poses([0.31], [0.2], [12.0]))
    one = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert one["x"]["nrmse"] is None
    assert one["n"] == 1
