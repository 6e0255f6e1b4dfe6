"""`compare --route`: the estimator's comparison drives routes in the sim, which it reaches
only through the driver the command line passes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import scenes
from simtwo_bridge.cli import main


def _route(path: Path, *points: tuple[float, float]) -> Path:
    path.write_text("".join(f"[[waypoint]]\nx = {x}\ny = {y}\n" for x, y in points))
    return path


def test_a_route_is_driven_with_an_estimator_behind_the_filter(bundled, tmp_path) -> None:
    from estimator.markers.baselines import load_estimator
    from sim.route_runs import drive_for_errors

    start = scenes.start_pose(bundled.robots[bundled.camera.robot])
    ahead = (start.x + 0.15 * math.cos(start.theta), start.y + 0.15 * math.sin(start.theta))
    run = drive_for_errors(bundled, _route(tmp_path / "r.toml", ahead),
                           load_estimator("analytic", bundled))  # fmt: skip
    assert (run.reached, run.waypoints) == (1, 1)
    assert run.true.shape == run.filtered.shape and run.true.shape[1] == 3
    np.testing.assert_allclose(run.true[0, :2], (start.x, start.y), atol=0.005)
    assert math.hypot(*(run.true[-1, :2] - run.true[0, :2])) > 0.1  # it drove the leg


def test_compare_needs_a_driver_for_a_route(tiny, tmp_path) -> None:
    from estimator.evaluation.compare import compare

    with pytest.raises(ValueError, match="driving a route needs the Python sim"):
        compare(tiny, [], [], tmp_path / "out", route=_route(tmp_path / "r.toml", (0, 0)))
    assert not (tmp_path / "out").exists()  # refused before any work


def test_the_compare_command_drives_its_route_in_the_sim(tiny, model_dir, bundled, tmp_path):
    start = scenes.start_pose(bundled.robots[bundled.camera.robot])
    route = _route(tmp_path / "here.toml", (start.x, start.y))  # reached where it starts
    out = tmp_path / "cmp"
    assert main(["compare", str(tiny), "--model", str(model_dir), "--out", str(out),
                 "--repeats", "1", "--robust-images", "4", "--trees", "5", "--route", str(route),
                 "--quiet"]) == 0  # fmt: skip
    rows = {r["name"]: r for r in json.loads((out / "comparison.json").read_text())["rows"]}
    driven = [r for n, r in rows.items() if n.endswith("+ filter, along here.toml")]
    assert len(driven) == 2  # the CNN and the analytic baseline
    assert all(r["note"].startswith("1/1 waypoints") for r in driven)
