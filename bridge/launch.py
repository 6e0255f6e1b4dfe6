"""Run ``simtwo-bridge serve`` as a subprocess and learn where it listens.

For programs that need a bridge beside them (the Python sim, the Pascal host, benchmarks,
tests): the server prints one ``listening:`` line per endpoint, then ``ready``.
"""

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
    """Start ``simtwo-bridge serve ARGS`` with its stderr in `log`; wait for "ready".

    Raises RuntimeError with the server's stderr when it exits or `timeout` seconds pass
    first.
    """
    err = log.open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "simtwo_bridge.cli", "serve", *args],
        stdout=subprocess.PIPE, stderr=err, text=True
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
