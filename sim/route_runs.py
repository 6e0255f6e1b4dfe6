"""A route driven in the sim as the estimator's comparison scores it (`simtwo-bridge compare
--route`): the estimator behind the pose filter, the true and filtered pose of every period."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import scenes
from estimator.evaluation.compare import RouteRun
from estimator.tracking.ekf import noise_for_model
from sim.closed_loop import drive_route, local_source
from sim.route import load_route
from sim.simulator import Sim

if TYPE_CHECKING:
    from estimator.estimate import Estimator


def drive_for_errors(scene: scenes.Scene, route: Path, estimator: Estimator) -> RouteRun:
    """Drive the route file `route` in a sim of `scene`, localized by `estimator` through the
    pose filter (its noise from the estimator's own metrics), rendering at the estimator's
    input size. Poses in SimTwo's world frame: m and rad."""
    plan = load_route(route)
    with Sim(scene, image_size=estimator.input_size, supersample=estimator.supersample) as sim:
        noise = noise_for_model(estimator.metrics)
        run = drive_route(sim, plan, local_source(estimator), noise=noise)
    true = np.array([(s.true.x, s.true.y, s.true.theta) for s in run.samples])
    filtered = np.array([(s.filtered.x, s.filtered.y, s.filtered.theta) for s in run.samples])
    return RouteRun(true, filtered, len(run.reached), len(plan.waypoints))
