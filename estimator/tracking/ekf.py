"""A pose filter: an extended Kalman filter fusing wheel odometry with the CNN's poses.

State (x m, y m, θ rad) in SimTwo's world frame. Prediction integrates each control
period's encoder counts as a differential drive (the arc's mid-point heading); its noise
grows with the distance each wheel rolled. An update takes one estimate (x, y, θ) with the
heading residual on the circle, unless the estimate is ambiguous (no marker seen) or its
Mahalanobis distance from the prediction is past the gate, an outlier: then odometry alone
carries the pose. A filter that has lost its pose (the robot hit something and its wheels
slipped, or it was carried) would gate out every good estimate from then on; so when enough
gated-out estimates in a row agree with one another and with the odometry between them, the
filter takes them instead (it relocalizes). The paper names this fusion as the missing piece
of its localization.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from scenes import Pose2D, Robot
from scenes.transforms import rotation, wrap_angle

GATE_99 = 11.345  # χ² with 3 degrees of freedom, 99 %: a good estimate passes 99 times in 100


@dataclass(frozen=True)
class Odometry:
    """A differential drive's odometry: wheel radius and track (distance between the wheels'
    contact points), m; encoder counts per wheel revolution."""

    wheel_radius: float
    track: float
    ppr: int

    def distances(self, counts_left: int, counts_right: int) -> tuple[float, float]:
        """Metres each wheel rolled for these encoder counts."""
        k = 2 * math.pi * self.wheel_radius / self.ppr
        return counts_left * k, counts_right * k

    def move(self, pose: Pose2D, counts_left: int, counts_right: int) -> Pose2D:
        """Dead reckoning: `pose` moved by one period's counts along the arc (its mid-point
        heading), world frame."""
        dl, dr = self.distances(counts_left, counts_right)
        ds, dth = (dl + dr) / 2.0, (dr - dl) / self.track
        mid = pose.theta + dth / 2.0
        return Pose2D(pose.x + ds * math.cos(mid), pose.y + ds * math.sin(mid),
                      wrap_angle(pose.theta + dth))  # fmt: skip


@dataclass(frozen=True)
class FilterNoise:
    """Noise of the filter's models. slip: odometry's variance per metre rolled, m²/m per
    wheel; estimate_xy (m) and estimate_theta (rad): standard deviations of one CNN estimate;
    gate: Mahalanobis² beyond which an estimate is an outlier; relocalize: how many gated-out
    estimates in a row, each within the gate of the ones before it (moved by odometry), make
    the filter take them instead of its own pose (0: never)."""

    slip: float = 1e-4
    estimate_xy: float = 0.01
    estimate_theta: float = math.radians(2.0)
    gate: float = GATE_99
    # 2 s at 25 Hz. A robot pinned against a machine's corner saw wrong poses that agreed
    # for up to 35 estimates in a row (docs/benchmarks.md, "With slipping wheels").
    relocalize: int = 50


# A model's test errors, taken at face value, make the filter follow its estimates more than
# it should along a route: there the estimates' errors persist from one period to the next,
# and the wheels slip less than `FilterNoise.slip` allows for (a robot's figure, kept for real
# wheels). The factor on the estimates' σ's was chosen along the shipped routes and checked on
# benchmarks/routes/ (benchmarks/bench_sim.py --noise-scale; docs/benchmarks.md). With wheels
# that slip as `slip` says (--slip), it changes little.
ESTIMATE_NOISE_FACTOR = 6.0


def noise_for_model(metrics: dict, base: FilterNoise | None = None) -> FilterNoise:
    """Estimate noise for a model from its test errors (model.json ``metrics``): σ from the
    median position error (for a 2-D Gaussian, 1.18 σ) and the median heading error
    (0.674 σ), each times ESTIMATE_NOISE_FACTOR; the defaults where the metrics do not say."""
    base = base or FilterNoise()
    mean = metrics.get("mean", {})
    xy, theta = mean.get("p50_pos_m"), mean.get("p50_theta_deg")
    k = ESTIMATE_NOISE_FACTOR
    return replace(
        base,
        estimate_xy=k * xy / 1.177 if xy else base.estimate_xy,
        estimate_theta=k * math.radians(theta / 0.674) if theta else base.estimate_theta,
    )


def odometry_of(robot: Robot) -> Odometry:
    """A differential drive's odometry from its first two axes: the wheels are the solids
    those joints turn; radius from the wheel's shape, track from the wheels' positions along
    the axle; left is the wheel on the robot's +y side, which must be axis 0."""
    joints = {j.name: j for j in robot.joints}
    wheels = []
    for name, _ in robot.axes[:2]:
        joint = joints[name]
        wheel = robot.solid(joint.body1 if joint.body1 != robot.main_body.name else joint.body2)
        wheels.append((joint, wheel))
    if len(wheels) != 2:
        raise ValueError(f"robot {robot.name} has no two driven wheels (axes 0 and 1)")
    main = robot.main_body.pose
    inv = rotation(main).T
    side = [float((inv @ (np.asarray(w.pose.position) - main.position))[1]) for _, w in wheels]
    if not side[0] > 0 > side[1]:
        raise ValueError(
            f"robot {robot.name}: axis 0 ({wheels[0][0].name}) is not the left wheel; the "
            "sim's odometry expects axis 0 left and axis 1 right"
        )
    ppr = wheels[0][0].drive.encoder_ppr
    return Odometry(wheel_radius=wheels[0][1].shape.radius, track=side[0] - side[1], ppr=ppr)


class PoseFilter:
    """EKF over (x, y, θ): `predict(counts)` each control period, `update(estimate)` when a
    CNN estimate comes; `pose` is the filtered pose."""

    def __init__(self, start: Pose2D, odometry: Odometry, noise: FilterNoise | None = None,
                 start_sigma: tuple[float, float] = (0.01, math.radians(2))) -> None:  # fmt: skip
        self.odometry = odometry
        self.noise = noise or FilterNoise()
        self._kf = ExtendedKalmanFilter(dim_x=3, dim_z=3)
        self._kf.x = np.array([start.x, start.y, start.theta], dtype=float)
        self._kf.P = np.diag([start_sigma[0] ** 2] * 2 + [start_sigma[1] ** 2])
        self._kf.R = np.diag([self.noise.estimate_xy**2] * 2 + [self.noise.estimate_theta**2])
        self.accepted = 0
        self.rejected = 0
        self.relocalized = 0  # times a run of outliers replaced the pose
        self._candidate: tuple[np.ndarray, np.ndarray, int] | None = None  # x, P, estimates

    @property
    def pose(self) -> Pose2D:
        x, y, theta = self._kf.x
        return Pose2D(float(x), float(y), wrap_angle(float(theta)))

    @property
    def covariance(self) -> np.ndarray:
        """3×3 covariance of (x, y, θ): m², m·rad, rad²."""
        return self._kf.P.copy()

    def predict(self, counts_left: int, counts_right: int) -> Pose2D:
        """Move the pose by one control period's encoder counts; returns the prediction."""
        self._kf.x, self._kf.P = self._moved(self._kf.x, self._kf.P, counts_left, counts_right)
        if self._candidate is not None:
            x, P, n = self._candidate
            self._candidate = (*self._moved(x, P, counts_left, counts_right), n)
        return self.pose

    def _moved(self, x: np.ndarray, P: np.ndarray, counts_left: int, counts_right: int):
        """State and covariance moved by one period's counts (odometry's Jacobians)."""
        dl, dr = self.odometry.distances(counts_left, counts_right)
        ds, dth = (dl + dr) / 2.0, (dr - dl) / self.odometry.track
        mid = x[2] + dth / 2.0
        c, s = math.cos(mid), math.sin(mid)
        # Jacobians of the motion with respect to the state (F) and to the wheel distances (W)
        F = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
        b = self.odometry.track
        W = np.array([
            [c / 2 + ds * s / (2 * b), c / 2 - ds * s / (2 * b)],
            [s / 2 - ds * c / (2 * b), s / 2 + ds * c / (2 * b)],
            [-1.0 / b, 1.0 / b],
        ])  # fmt: skip
        M = np.diag([self.noise.slip * abs(dl) + 1e-12, self.noise.slip * abs(dr) + 1e-12])
        moved = self.odometry.move(Pose2D(*x), counts_left, counts_right)
        return np.array([moved.x, moved.y, moved.theta]), F @ P @ F.T + W @ M @ W.T

    def update(self, estimate: Pose2D, ambiguous: bool = False) -> bool:
        """Fuse one CNN estimate; returns False (and leaves the pose) when it is ambiguous or
        an outlier, unless it completes a run of outliers that relocalizes the filter."""
        if ambiguous:
            return False
        z = np.array([estimate.x, estimate.y, estimate.theta], dtype=float)
        R = self._kf.R
        if _within(z, self._kf.x, self._kf.P + R, self.noise.gate):
            self._kf.update(z, lambda _: np.eye(3), lambda x: x, residual=_residual)
            self._kf.x[2] = wrap_angle(float(self._kf.x[2]))
            self._candidate = None
            self.accepted += 1
            return True
        self.rejected += 1
        # The run of outliers so far, fused into a pose of its own and moved with the
        # odometry like the filter's: a long enough run replaces the filter's pose, an
        # outlier that disagrees with the run starts a new one.
        run = self._candidate
        if run is not None and _within(z, run[0], run[1] + R, self.noise.gate):
            x, P, n = run
            K = P @ np.linalg.inv(P + R)
            x = x + K @ _residual(z, x)
            x[2] = wrap_angle(float(x[2]))
            self._candidate = (x, (np.eye(3) - K) @ P, n + 1)
        else:
            self._candidate = (z, R.copy(), 1)
        if not 0 < self.noise.relocalize <= self._candidate[2]:
            return False
        self._kf.x, self._kf.P = self._candidate[0].copy(), self._candidate[1].copy()
        self._candidate = None
        self.relocalized += 1
        return True


def _within(z: np.ndarray, x: np.ndarray, S: np.ndarray, gate: float) -> bool:
    """Whether `z` is within Mahalanobis² `gate` of `x` for the innovation covariance `S`."""
    innovation = _residual(z, x)
    return float(innovation @ np.linalg.solve(S, innovation)) <= gate


def _residual(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a − b with the heading difference taken on the circle."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[2] = wrap_angle(float(d[2]))
    return d
