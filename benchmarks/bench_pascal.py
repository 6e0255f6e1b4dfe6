"""Headless Pascal runs: Control calls per second, and the route error of the shipped route
script against the same route driven by the Python follower, both through one bridge.

Usage: python benchmarks/bench_pascal.py [--model MODEL_DIR] [--seconds S]

Waypoints count as reached, for both, when the true position comes within their tolerance
plus 2 cm. Rows of the speed table: a script that only sets two wheel voltages against the same
controller in Python (the lock-step link's own cost), then the route script and the Python
follower along routes/tour.toml, each sending the true pose to the bridge every period
(co-simulation: the bridge renders and estimates). Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import datetime
import platform
import tempfile
import time
from pathlib import Path

from bench_sim import _rtf  # this folder is on sys.path when run as a script

import scenes
from bridge.client import Client
from bridge.launch import start_server
from estimator.model.inference import BUNDLED_MODEL
from estimator.model.modeldir import read_model_info
from estimator.tracking.ekf import noise_for_model
from pascal.build import compile_script
from pascal.lockstep import Host
from pascal.run import Visits, run_script
from sim.closed_loop import bridge_source, drive_route, errors
from sim.report import error_cells
from sim.route import ROUTES, load_route
from sim.simulator import Sim

CONSTANT = """procedure Control;
begin
  SetAxisVoltageRef(0, 0, 2.0);
  SetAxisVoltageRef(0, 1, 2.2);
end;
"""


def _host(binary, scene, sim, constants=None, udp=None) -> Host:
    constants = constants or scene.constants
    return Host(binary, period=sim.period, dt=sim.physics.dt, constants=constants, udp=udp)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, default=BUNDLED_MODEL)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated s of the first rows")
    args = ap.parse_args()
    scene = scenes.load(scenes.BUNDLED_SCENE)
    route = load_route(scene.folder / ROUTES / "tour.toml")
    work = Path(tempfile.mkdtemp(prefix="bench-pascal-"))
    (work / "constant.pas").write_text(CONSTANT)
    constant_bin = compile_script(work / "constant.pas", work / "cache")
    route_bin = compile_script("route", work / "cache")
    print(f"{datetime.date.today()}, {platform.machine()}, model {args.model}\n")

    # The same controller in Python: bench_sim's real-time factor, in calls per second
    speed = {"python, constant volts": _rtf(scene, (64, 48), args.seconds) / 0.04}
    with Sim(scene, image_size=(64, 48)) as sim, _host(constant_bin, scene, sim) as host:
        run = run_script(sim, host, seconds=args.seconds)
        speed["pascal, constant volts"] = run.periods / run.wall_s

    server = start_server(["--model", str(args.model), "--udp", "127.0.0.1:0"],
                          work / "serve.log")  # fmt: skip
    port = server.udp[1]
    try:
        constants = {**scene.constants, "BRIDGEPORT": port}
        with Sim(scene, image_size=(64, 48)) as sim, _host(
            route_bin, scene, sim, constants, ("127.0.0.1", 0)
        ) as host:  # fmt: skip
            pascal = run_script(sim, host, seconds=120, route=route, bridge_port=port)
        speed["pascal route script, bridge every period"] = pascal.periods / pascal.wall_s
        noise = noise_for_model(read_model_info(args.model).metrics)
        client = Client(f"udp://127.0.0.1:{port}", timeout=5.0)
        try:
            with Sim(scene, image_size=(64, 48)) as sim:
                t0 = time.perf_counter()
                python = drive_route(sim, route, bridge_source(client), seconds=120, noise=noise)
                wall = time.perf_counter() - t0
        finally:
            client.close()
        speed["python follower, bridge every period"] = len(python.samples) / wall
    finally:
        server.stop()

    base = speed["python, constant volts"]
    print("| loop | Control calls per wall-clock s | real-time factor | vs Python, constant |")
    print("|---|--:|--:|--:|")
    for name, rate in speed.items():
        print(f"| {name} | {rate:.1f} | {rate * 0.04:.2f} | {rate / base:.2f}× |")
    ratio = (
        speed["pascal route script, bridge every period"]
        / speed["python follower, bridge every period"]
    )
    print(f"\nPascal route script / Python follower: {ratio:.2f}×\n")

    print("| driver | reached | finished at [s] | pose from | position error mean / p95 / max "
          "[mm] | heading error mean / p95 / max [°] |")  # fmt: skip
    print("|---|--:|--:|---|--:|--:|")
    for name, traj in (("pascal route script", pascal.trajectory), ("python follower", python)):
        e = errors(traj)
        visits = Visits(route)  # by the true pose, for both
        for sample in traj.samples:
            visits.update(sample.t, sample.true)
        reached = visits.reached
        end = reached[-1] if reached else float("nan")
        for key, label in (("odometry", "odometry alone"), ("estimates", "raw estimates"),
                           ("filter", "filter")):  # fmt: skip
            print(f"| {name} | {len(reached)}/{len(route.waypoints)} | {end:.1f} | "
                  f"{label} | {error_cells(e[key])} |")  # fmt: skip


if __name__ == "__main__":
    main()
