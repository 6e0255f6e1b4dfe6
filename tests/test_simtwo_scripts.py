"""SimTwo's own scripts, unchanged, on their own scenes: every ``control.pas`` of the
compatibility scenes compiles and runs headless for 30 s of simulated time without a
run-time error, writes its sheet, trails and WriteLn output, and does what it is written to
do."""

from __future__ import annotations

import csv
import json
import shutil
import socket
import threading
from pathlib import Path

import pytest

from pascal.build import INSTALL_HINT
from simtwo_bridge.cli import main

SECONDS = 30.0


@pytest.fixture(scope="module")
def cache(tmp_path_factory, monkeypatch_module) -> Path:
    if shutil.which("fpc") is None:
        pytest.skip(f"Free Pascal (fpc) is not on the PATH: {INSTALL_HINT}")
    folder = tmp_path_factory.mktemp("pascal-cache")
    monkeypatch_module.setenv("SIMTWO_BRIDGE_CACHE", str(folder))
    return folder


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def run(scene: Path, out: Path, *extra: str) -> dict:
    """``pascal run`` of the scene's own control.pas; the summary it wrote."""
    code = main(["pascal", "run", str(scene / "control.pas"), "--seconds", str(SECONDS),
                 "--script-port", "0", "--out", str(out), "--quiet", *extra])  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"] is None, summary["error"]
    assert code == 0
    assert summary["seconds"] >= SECONDS - 0.1
    for name in ("trajectory.csv", "paths.png", "summary.md", "script.log", "sheet.csv"):
        assert (out / name).is_file(), name
    return summary


def sheet_history(out: Path) -> list[dict]:
    with (out / "sheet.csv").open() as f:
        return list(csv.DictReader(f))


def true_path(out: Path) -> list[tuple[float, float]]:
    with (out / "trajectory.csv").open() as f:
        return [(float(r["true_x"]), float(r["true_y"])) for r in csv.DictReader(f)]


@pytest.mark.parametrize("name", ["RobotFactoryPro2022", "base"])
def test_an_empty_script_leaves_the_robot_where_it_stands(name, simtwo_scenes, cache, tmp_path):
    summary = run(simtwo_scenes / name, tmp_path)
    path = true_path(tmp_path)
    (x0, y0), (x1, y1) = path[0], path[-1]
    assert abs(x1 - x0) < 0.005 and abs(y1 - y0) < 0.005  # no reference was set
    assert summary["sheet"] == [] and summary["api_calls"] == 0


def test_robotfactory_lite_drives_by_its_serial_protocol(simtwo_scenes, cache, tmp_path):
    # The script's serial protocol (an Arduino's): channel letter + 8 hex digits. M and Q are
    # the two wheels' PWM (of 255, × 7.4 V): 200 on both drives the AGV straight ahead.
    commands = tmp_path / "serial.txt"
    commands.write_bytes(b"M000000C8Q000000C8")
    out = tmp_path / "run"
    run(simtwo_scenes / "RobotFactoryLite2022", out, "--serial", str(commands))
    path = true_path(out)
    moved = ((path[-1][0] - path[0][0]) ** 2 + (path[-1][1] - path[0][1]) ** 2) ** 0.5
    assert moved > 0.3  # it drove where the serial commands told it
    cells = {(int(c["row"]), int(c["col"])): c["text"] for c in sheet_history(out)}
    assert cells[(2, 2)] == "Serial"  # Initialize's mode
    history = sheet_history(out)
    counts = [int(c["text"]) for c in history if (c["row"], c["col"]) == ("10", "2")]
    assert max(counts) > 0  # the encoders counted (GetAxisOdo, written each call)
    lines = {c["text"] for c in history if c["row"] in "56789" and c["col"] == "2"}
    assert len(lines) > 1  # the floor-line sensors saw the track change as it drove
    sent = (out / "serial_out.txt").read_bytes()
    assert sent.startswith(b"R") and b"I" in sent and b"G00000000" in sent


def test_default_scene_sends_its_laser_scan_and_fills_the_sheet(simtwo_scenes, cache, tmp_path):
    scan = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    scan.bind(("127.0.0.1", 9876))  # where the script sends its ranger's scan
    scan.settimeout(0.2)
    got: list[bytes] = []
    done = threading.Event()

    def listen() -> None:
        while len(got) < 5 and not done.is_set():
            try:
                got.append(scan.recv(4096))
            except TimeoutError:
                continue

    listener = threading.Thread(target=listen)
    listener.start()
    try:
        summary = run(simtwo_scenes / "default", tmp_path)
    finally:
        done.set()
        listener.join()
        scan.close()
    assert "Test" in (tmp_path / "script.log").read_text()  # Initialize's WriteLn
    cells = {(int(c["row"]), int(c["col"])): c["text"] for c in sheet_history(tmp_path)}
    assert {cells[(23, k)] for k in (1, 2, 3)} and (1, 10) in cells  # the thing's colour
    assert got and got[0][:3] == b"HA1" and len(got[0]) == 3 + 2 * 682  # the scan, as words
    # nobody answers: the host stops waiting for replies after three calls in vain
    assert summary["waited_in_vain"] == 3


def test_cartpole_answers_its_python_peer_and_resets(simtwo_scenes, cache, tmp_path):
    # CartPole's peer (CartPole_SimTwo.py) listens on 9810 for the state and answers with a
    # force "u" or "reset"; the reset moves the cart home and draws the target as a trail.
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 9810))
    peer.settimeout(2.0)
    states: list[bytes] = []

    def answer() -> None:
        while True:
            try:
                data, source = peer.recvfrom(4096)
            except (TimeoutError, OSError):
                return
            states.append(data)
            reply = b"reset\r\n" if len(states) == 10 else b"u\r\n2.0\r\n"
            peer.sendto(reply, source)

    answerer = threading.Thread(target=answer)
    answerer.start()
    try:
        run(simtwo_scenes / "CartPole", tmp_path)
    finally:
        peer.close()
        answerer.join()
    assert len(states) > 700  # one state per Control call
    first = states[0].split(b"\r\n")
    assert first[0] == b"a" and first[3] == b"b"  # name, value, empty line, as SimTwo sends
    xs = [float(s.split(b"\r\n")[1]) for s in states]
    assert max(xs) - min(xs) > 0.05  # the force moved the cart along its slider
    log = (tmp_path / "script.log").read_text()
    assert "Reseted Scene" in log and "target: " in log
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["api_calls"] > 8 * 700
