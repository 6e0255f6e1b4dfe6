"""A SimTwo script driving the Python sim: the host runs Control once per script period, the
sim applies the references it set and steps the physics for that period.

The trajectory is recorded as `sim.closed_loop`'s is (true, estimated, filtered, odometry) from what
the Python side sees: the true pose and encoder counts from the sim, and the estimate and
filtered pose from the bridge's replies the script read, each matched by ``seq`` to the period
whose query it answers. A period whose query got no filtered pose has the last one moved by the
encoder counts (what the route script steers by). For a robot that is no differential
drive (or a scene without a camera) the odometry columns are the true pose.

The script's calls of the sim's functions go to `sim.api` (`pascal.dispatch`). As in
SimTwo, the first Control call comes after one script period of physics, not at t = 0.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from bridge.protocol import decode_udp_reply, parse_udp
from bridge.textproto import ProtocolError
from estimator.estimate import Estimate
from estimator.tracking.ekf import Odometry
from pascal.dispatch import Dispatcher
from pascal.lockstep import Host, Outcome
from scenes import Pose2D
from sim.closed_loop import Sample, Trajectory
from sim.route import Route
from sim.simtwo_api import SimTwoAPI
from sim.simulator import Sim

AT_REST = 0.05  # rad/s: wheel speeds below this count as standing still


@dataclass
class ScriptRun:
    """A script's run: its trajectory, its WriteLn lines (sim time s, text), the exception
    that stopped it, and counts of its queries to the bridge."""

    trajectory: Trajectory
    log: list[tuple[float, str]] = field(default_factory=list)
    error: str | None = None
    queries: int = 0
    answered: int = 0  # queries answered with an estimate (the script read the reply)
    waited_in_vain: int = 0  # replies the host waited for and did not get
    calls: int = 0  # the script's calls of the sim's functions
    wall_s: float = 0.0

    @property
    def periods(self) -> int:
        return len(self.trajectory.samples)


@dataclass
class Visits:
    """A route's waypoints reached by the true position, in order: within each waypoint's
    tolerance plus `margin` (m). `reached` holds the times (s)."""

    route: Route
    margin: float = 0.02
    reached: list[float] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return len(self.reached) == len(self.route.waypoints)

    def update(self, t: float, true: Pose2D) -> None:
        if not self.complete:
            wp = self.route.waypoints[len(self.reached)]
            if math.hypot(true.x - wp.x, true.y - wp.y) <= wp.tolerance + self.margin:
                self.reached.append(t)


def run_script(
    sim: Sim,
    host: Host,
    *,
    seconds: float,
    route: Route | None = None,
    bridge_port: int | None = None,
    margin: float = 0.02,
    progress: Callable[[float], None] | None = None,
    echo: Callable[[float, str], None] | None = None,
    before: Callable[[Sim], None] | None = None,
) -> ScriptRun:
    """Run the script for at most `seconds` of simulated time; `progress(t)` after each period
    and `echo(t, line)` for each WriteLn line (t: simulated s); `before(sim)` before each
    Control call (to publish the camera frame the call's state shows).

    With a `route`, its waypoints count as reached when the true position comes within their
    tolerance plus `margin` (m), in order, and the run ends once all are reached and the robot
    has stood still for the last stop plus 0.5 s. Queries are the datagrams sent to
    `bridge_port` (any port when None) that parse as pose requests.
    """
    robot = sim.robot
    odometry = _odometry(sim)
    dispatcher = Dispatcher(sim.api)
    route = route or Route("script", ())
    run = ScriptRun(Trajectory(route))
    started = time.perf_counter()
    times, trues, counts, dead = [], [], [], []
    estimates: dict[int, Estimate] = {}  # sample index → the estimate answering its query
    filtered: dict[int, Pose2D] = {}
    sent_at: dict[int, int] = {}  # seq → the sample whose call sent it
    visits = Visits(route, margin)
    waypoints: list[int] = []
    rest = 0.0
    outcome: list[Outcome] = []

    def controller(api: SimTwoAPI) -> None:
        outcome.append(host.control(dispatcher, sim.time))

    # SimTwo's first script call comes once a script period of physics has run
    end = sim.calls + round(seconds / sim.period)
    sim.step()
    pose = sim.pose()
    while sim.calls < end:
        k = len(times)
        t, true = sim.time, sim.pose()
        if before is not None:
            before(sim)
        sim.step(controller)
        result = outcome.pop()
        if odometry is not None:
            left, right = sim.api.GetAxisOdo(robot, 0), sim.api.GetAxisOdo(robot, 1)
            pose = odometry.move(pose, left, right)
        else:
            left, right, pose = 0, 0, true
        times.append(t)
        trues.append(true)
        counts.append((left, right))
        dead.append(pose)
        for line in result.log:
            run.log.append((t, line))
            if echo is not None:
                echo(t, line)
        run.waited_in_vain += result.missing
        run.calls += result.calls
        _match_replies(result, sent_at, estimates, filtered, run)
        for datagram in result.sent:
            if bridge_port is None or datagram.port == bridge_port:
                try:
                    sent_at[parse_udp(datagram.data).seq] = k
                    run.queries += 1
                except ProtocolError:
                    pass
        if route.waypoints:
            visits.update(t, true)
            still = odometry is None or all(abs(sim.api.GetAxisSpeed(robot, a)) < AT_REST
                                            for a in (0, 1))  # fmt: skip
            rest = rest + sim.period if still else 0.0
        waypoints.append(len(visits.reached))
        if progress is not None:
            progress(t)
        if result.error is not None:
            run.error = result.error
            break
        if sim.api.closed:
            break  # CloseSimTwo
        if route.waypoints and visits.complete and rest >= route.waypoints[-1].stop + 0.5:
            break
    run.wall_s = time.perf_counter() - started
    # The filtered pose of each period: the bridge's, else the last one moved by the counts.
    steer = None
    for k, t in enumerate(times):
        if k in filtered:
            steer = filtered[k]
        elif steer is not None and odometry is not None:
            steer = odometry.move(steer, *counts[k])
        run.trajectory.samples.append(Sample(t, trues[k], estimates.get(k),
                                             steer or dead[k], dead[k], waypoints[k]))  # fmt: skip
    run.trajectory.reached = visits.reached
    run.trajectory.accepted = len(estimates)
    run.trajectory.rejected = run.queries - len(estimates)
    return run


def _odometry(sim: Sim) -> Odometry | None:
    """The reported robot's wheel odometry, None when it is no differential drive."""
    try:
        return sim.odometry()
    except (ValueError, KeyError):
        return None


def _match_replies(result: Outcome, sent_at: dict[int, int], estimates: dict[int, Estimate],
                   filtered: dict[int, Pose2D], run: ScriptRun) -> None:  # fmt: skip
    """Replies the script read in this call, filed under the period whose query they answer."""
    for data in result.received:
        try:
            reply = decode_udp_reply(data)
        except ProtocolError:
            continue
        k = sent_at.pop(reply.seq, None) if reply.seq is not None else None
        if k is None or not reply.ok:
            continue
        run.answered += 1
        estimates[k] = reply.estimate()
        if reply.filtered is not None:
            filtered[k] = reply.filtered
