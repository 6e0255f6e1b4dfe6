"""SimTwo's own scripts headless: the real-time factor of each compatibility scene's
``control.pas`` on its own scene (``pascal run``, as tests/test_simtwo_scripts.py runs them).

Usage: python benchmarks/bench_simtwo_scripts.py [--scenes DIR] [--seconds S]

Each script runs for S s of simulated time (30 by default) with the inputs the tests give it:
RobotFactoryLite2022 gets serial commands that drive it straight ahead, CartPole a peer on
UDP 9810 answering its state with a force. The baseline, measured in the same run: the same
scene in the Python sim for the same time with no controller (physics and sensors alone).
Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import platform
import socket
import tempfile
import threading
import time
from pathlib import Path

import scenes
from simtwo_bridge.cli import main

SCENES = ["RobotFactoryPro2022", "RobotFactoryLite2022", "base", "default", "CartPole"]


def _cartpole_peer(stop: threading.Event) -> threading.Thread:
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 9810))
    peer.settimeout(0.2)

    def answer() -> None:
        while not stop.is_set():
            try:
                _, source = peer.recvfrom(4096)
            except TimeoutError:
                continue
            peer.sendto(b"u\r\n2.0\r\n", source)
        peer.close()

    thread = threading.Thread(target=answer)
    thread.start()
    return thread


def _sim_alone(scene: scenes.Scene, seconds: float) -> float:
    """Real-time factor of the scene's physics and sensors with no controller."""
    from sim.simulator import Sim

    with Sim(scene, image_size=(64, 48)) as sim:
        periods = round(seconds / sim.period)
        started = time.perf_counter()
        for _ in range(periods):
            sim.step()
        return periods * sim.period / (time.perf_counter() - started)


ROUND_TRIPS = """procedure Control;
var i: Integer; v: Double;
begin
  for i := 1 to 1000 do
    v := GetRCValue(1, 1);
end;
"""


def _round_trip_us(tmp: Path) -> float:
    """Microseconds per call of a sim function (GetRCValue) from a script, round trip."""
    from pascal.build import compile_script
    from pascal.dispatch import Dispatcher
    from pascal.lockstep import Host
    from sim.simulator import Sim

    (tmp / "round_trips.pas").write_text(ROUND_TRIPS)
    binary = compile_script(tmp / "round_trips.pas")
    with Sim(scenes.load(scenes.BUNDLED_SCENE), image_size=(64, 48)) as sim, Host(
        binary, period=sim.period, dt=sim.physics.dt, udp=None
    ) as host:  # fmt: skip
        dispatcher = Dispatcher(sim.api)
        host.control(dispatcher, 0.0)  # warm up
        started = time.perf_counter()
        for _ in range(5):
            host.control(dispatcher, 0.0)
        return (time.perf_counter() - started) / 5000 * 1e6


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    shared = Path(__file__).resolve().parents[2] / "shared" / "simtwo-scenes"
    ap.add_argument("--scenes", type=Path, default=shared)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"{args.seconds:g} s of simulated time each\n")  # fmt: skip
    print("| scene | robots | Control calls | calls of the sim's functions per call | "
          "real-time factor | sim alone, no script | script run / sim alone |\n"
          "|---|--:|--:|--:|--:|--:|--:|")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        trip = _round_trip_us(Path(tmp))
        for name in SCENES:
            folder = args.scenes / name
            extra = []
            if name == "RobotFactoryLite2022":
                (Path(tmp) / "serial.txt").write_bytes(b"M000000C8Q000000C8")
                extra = ["--serial", str(Path(tmp) / "serial.txt")]
            stop = threading.Event()
            peer = _cartpole_peer(stop) if name == "CartPole" else None
            out = Path(tmp) / name
            try:
                with contextlib.redirect_stdout(io.StringIO()):  # the runs' own summaries
                    main(["pascal", "run", str(folder / "control.pas"), "--seconds",
                          str(args.seconds), "--script-port", "0", "--out", str(out),
                          "--quiet", *extra])  # fmt: skip
            finally:
                stop.set()
                if peer is not None:
                    peer.join()
            s = json.loads((out / "summary.json").read_text())
            scene = scenes.load(folder)
            alone = _sim_alone(scene, args.seconds)
            per_call = s["api_calls"] / max(1, s["control_calls"])
            rtf = s["real_time_factor"]
            print(f"| {name} | {len(scene.robots)} | {s['control_calls']} | {per_call:.0f} | "
                  f"{rtf:.2f} | {alone:.2f} | {rtf / alone:.2f}× |", flush=True)  # fmt: skip
    print(f"\nOne call of a sim function from a script (GetRCValue), round trip: {trip:.0f} µs")


if __name__ == "__main__":
    main_()
