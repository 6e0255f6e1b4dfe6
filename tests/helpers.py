"""Small helpers the test modules share."""

from __future__ import annotations

import queue
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import scenes

SIZE = (64, 48)  # px: the tiny datasets' images
FAST = {"repeats": 2, "max_epochs": 12, "batch_size": 32}  # training settings for tiny sets


def collect_square(out: Path, scene: scenes.Scene, **sampling) -> Path:
    """A dataset of the bundled scene's 4 cm square at the field centre, 64×48 px."""
    from estimator.collect import collect
    from estimator.freespace import free_space
    from estimator.sampling import make_spec

    space = free_space(scene, scene.camera.robot)
    spec = make_spec(space, region=(-0.02, -0.02, 0.02, 0.02), **sampling)
    collect(scenes.BUNDLED_SCENE, out, spec, size=SIZE, workers=1, progress=False)
    return out


def write(folder: Path, **files: str) -> Path:
    """Write files into `folder`; a double underscore in a name stands for a dot."""
    for name, text in files.items():
        (folder / name.replace("__", ".")).write_text(text)
    return folder


BAD_TEXTURES = """<obstacles><cuboid><size x='1' y='1' z='0.01'/>
  <texture name='gone.png' scale='1'/></cuboid>
  <cuboid><size x='1' y='1' z='0.01'/><pos x='2' y='0' z='0'/>
  <texture name='broken.png' scale='1'/></cuboid></obstacles>"""


@dataclass
class ServerProcess:
    """A ``simtwo-bridge serve`` subprocess and what it said it listens on."""

    proc: subprocess.Popen
    log: Path  # its stderr
    udp: tuple[str, int] | None = None
    zmq: str | None = None
    lines: list[str] = field(default_factory=list)
    reader: threading.Thread | None = None

    def stop(self, sig: int = signal.SIGTERM) -> tuple[int, str]:
        """Send `sig`, wait; returns the exit status and the stderr text."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.reader.join()
        self.proc.stdout.close()
        return self.proc.returncode, self.log.read_text()

    def rss_kb(self) -> int:
        """Resident memory of the server now, kB (Linux)."""
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise RuntimeError("no VmRSS line")


def start_server(args: list[str], log: Path, timeout: float = 120.0) -> ServerProcess:
    """Start ``simtwo-bridge serve ARGS`` and wait for its "ready" line."""
    err = log.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "bridge.cli", "serve", *args],
        stdout=subprocess.PIPE, stderr=err, text=True, cwd=Path(__file__).resolve().parents[1],
    )  # fmt: skip
    err.close()
    server = ServerProcess(proc, log)
    lines: queue.Queue[str] = queue.Queue()
    # A thread reads stdout: select() cannot see lines already in the file's buffer.
    server.reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout])
    server.reader.start()
    deadline = time.monotonic() + timeout
    while True:
        try:
            line = lines.get(timeout=0.1).strip()
        except queue.Empty:
            line = None
        if line is None and (proc.poll() is not None or time.monotonic() > deadline):
            proc.kill()
            proc.wait()
            server.reader.join()
            proc.stdout.close()
            raise RuntimeError(f"the server did not start:\n{log.read_text()}")
        if line is None:
            continue
        server.lines.append(line)
        if line == "ready":
            return server
        if m := re.match(r"listening: udp ([\d.]+):(\d+)", line):
            server.udp = (m[1], int(m[2]))
        if m := re.match(r"listening: zmq (\S+)", line):
            server.zmq = m[1]
