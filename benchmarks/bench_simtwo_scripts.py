"""SimTwo's own scripts headless: the real-time factor of each compatibility scene's
``control.pas`` on its own scene (``pascal run``, as tests/test_simtwo_scripts.py runs them).

Usage: python benchmarks/bench_simtwo_scripts.py [--scenes DIR] [--seconds S]

Each script runs for S s of simulated time (30 by default) with the inputs the tests give it:
RobotFactoryLite2022 gets serial commands that drive it straight ahead, CartPole a peer on
UDP 9810 answering its state with a force. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import socket
import tempfile
import threading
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


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    shared = Path(__file__).resolve().parents[2] / "shared" / "simtwo-scenes"
    ap.add_argument("--scenes", type=Path, default=shared)
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    print(f"{datetime.date.today()}, {platform.processor() or platform.machine()}, "
          f"{args.seconds:g} s of simulated time each\n")  # fmt: skip
    print("| scene | robots | Control calls | calls of the sim's functions per call | "
          "real-time factor |\n|---|--:|--:|--:|--:|")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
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
                main(["pascal", "run", str(folder / "control.pas"), "--seconds",
                      str(args.seconds), "--script-port", "0", "--out", str(out), "--quiet",
                      *extra])  # fmt: skip
            finally:
                stop.set()
                if peer is not None:
                    peer.join()
            s = json.loads((out / "summary.json").read_text())
            robots = len(scenes.load(folder).robots)
            per_call = s["api_calls"] / max(1, s["control_calls"])
            print(f"| {name} | {robots} | {s['control_calls']} | {per_call:.0f} | "
                  f"{s['real_time_factor']:.2f} |", flush=True)  # fmt: skip


if __name__ == "__main__":
    main_()
