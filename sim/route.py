"""Routes (waypoints in a TOML file) and a follower that drives a differential robot along
them with SimTwo's script functions, steering by a pose it is given (the filter's, never the
true one).

A route file:

    name = "incoming warehouse to machine A"
    [[waypoint]]
    x = -0.45          # m, world frame
    y = -0.30
    theta_deg = 90     # optional: turn to this heading on arrival (degrees, CCW)
    stop_s = 1.0       # optional: wait there (s)
    tolerance = 0.03   # optional: how near counts as there (m, default 0.03)
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from estimator.tracking.ekf import Odometry
from scenes import Pose2D, Scene
from scenes.model import Drive
from scenes.transforms import wrap_angle
from sim.motor import volts_for_speed
from sim.simtwo_api import SimTwoAPI

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

DEFAULT_TOLERANCE = 0.03  # m
HEADING_TOLERANCE = math.radians(5)
ROUTES = "routes"  # folder of a scene with its route files


class RouteError(ValueError):
    """A route file that cannot be followed; the message names the file and the field."""


@dataclass(frozen=True)
class Waypoint:
    """Where to go (m, world frame); optional heading on arrival (rad) and stop (s)."""

    x: float
    y: float
    theta: float | None = None
    stop: float = 0.0
    tolerance: float = DEFAULT_TOLERANCE


@dataclass(frozen=True)
class Route:
    name: str
    waypoints: tuple[Waypoint, ...]
    source: Path | None = None


def scene_route(scene: Scene, name: str = "tour") -> Path:
    """The route file `name` shipped with `scene`: ROUTES/NAME.toml in its folder."""
    return scene.folder / ROUTES / f"{name}.toml"


def load_route(path: str | Path) -> Route:
    """The route in a TOML file; RouteError naming the file and field when it is wrong."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise RouteError(f"{path}: cannot read: {e.strerror}") from e
    except tomllib.TOMLDecodeError as e:
        raise RouteError(f"{path}: not TOML: {e}") from e
    points = data.get("waypoint")
    if not isinstance(points, list) or not points:
        raise RouteError(f"{path}: no [[waypoint]] tables")
    unknown = sorted(set(data) - {"name", "waypoint"})
    if unknown:
        raise RouteError(f"{path}: unknown key {unknown[0]!r} (known: name, waypoint)")
    return Route(str(data.get("name", path.stem)),
                 tuple(_waypoint(path, i, p) for i, p in enumerate(points, 1)), path)  # fmt: skip


def _waypoint(path: Path, i: int, p: dict) -> Waypoint:
    where = f"{path}: waypoint {i}"
    known = {"x", "y", "theta_deg", "stop_s", "tolerance"}
    unknown = sorted(set(p) - known)
    if unknown:
        raise RouteError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")

    def num(key: str, default: float | None = None) -> float | None:
        if key not in p:
            if default is None and key in ("x", "y"):
                raise RouteError(f"{where}: {key} is missing")
            return default
        v = p[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise RouteError(f"{where}: {key} = {v!r} is not a finite number")
        return float(v)

    theta = num("theta_deg")
    tolerance = num("tolerance", DEFAULT_TOLERANCE)
    stop = num("stop_s", 0.0)
    if tolerance <= 0 or stop < 0:
        raise RouteError(f"{where}: tolerance must be > 0 and stop_s ≥ 0")
    return Waypoint(num("x"), num("y"), None if theta is None else math.radians(theta), stop,
                    tolerance)  # fmt: skip


@dataclass
class FollowerGains:
    """Speeds (m/s, rad/s) and gains of the go-to-point law."""

    max_speed: float = 0.25
    max_turn: float = 2.5
    k_distance: float = 2.0  # 1/s: speed per metre to go
    k_heading: float = 4.0  # 1/s: turn rate per radian of heading error
    turn_in_place: float = math.radians(40)  # turn on the spot beyond this heading error


@dataclass
class Follower:
    """Drives along `route`: each control call takes the pose to steer by and sets the
    wheel voltages of axes 0 (left) and 1 (right) of robot `robot`."""

    route: Route
    odometry: Odometry
    drives: tuple[Drive, Drive]
    robot: int = 0
    gains: FollowerGains = field(default_factory=FollowerGains)
    index: int = 0  # the waypoint being driven to
    waiting: float = 0.0  # s left of a stop
    reached: list[float] = field(default_factory=list)  # time each waypoint was reached

    @property
    def done(self) -> bool:
        return self.index >= len(self.route.waypoints)

    def control(self, api: SimTwoAPI, pose: Pose2D, t: float) -> None:
        """One control period at time `t` (s), steering by `pose`."""
        v, w = self._command(pose, t, api.ScriptPeriod())
        r, b = self.odometry.wheel_radius, self.odometry.track
        for axis, rim in ((0, v - w * b / 2), (1, v + w * b / 2)):
            volts = volts_for_speed(self.drives[axis], rim / r)
            api.SetAxisVoltageRef(self.robot, axis, volts)

    def _command(self, pose: Pose2D, t: float, period: float) -> tuple[float, float]:
        g = self.gains
        if self.done:
            return 0.0, 0.0
        wp = self.route.waypoints[self.index]
        dx, dy = wp.x - pose.x, wp.y - pose.y
        dist = math.hypot(dx, dy)
        if dist > wp.tolerance and self.waiting == 0.0:
            err = wrap_angle(math.atan2(dy, dx) - pose.theta)
            w = _clamp(g.k_heading * err, g.max_turn)
            if abs(err) > g.turn_in_place:
                return 0.0, w
            return min(g.max_speed, g.k_distance * dist) * math.cos(err), w
        if wp.theta is not None and self.waiting == 0.0:
            err = wrap_angle(wp.theta - pose.theta)
            if abs(err) > HEADING_TOLERANCE:
                return 0.0, _clamp(g.k_heading * err, g.max_turn)
        if self.waiting == 0.0:
            self.reached.append(t)
            self.waiting = wp.stop if wp.stop > 0 else -1.0
        if self.waiting > 0:
            self.waiting = max(0.0, self.waiting - period)
            if self.waiting > 0:
                return 0.0, 0.0
        self.waiting = 0.0
        self.index += 1
        return 0.0, 0.0


def _clamp(v: float, limit: float) -> float:
    return max(-limit, min(limit, v))
