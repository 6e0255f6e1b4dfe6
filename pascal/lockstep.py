"""The lock-step link between the Python sim and a compiled script host (docs/pascal.md).

The host runs as a subprocess; its standard input and output carry one text line per item.
Before each Control call the sim sends "step"; the host runs the script once. The script's
calls of the sim's functions come as ``call`` lines during it, each answered at once by a
`pascal.dispatch.Dispatcher`; the call ends with the script's WriteLn lines and the datagrams
it sent and read. Nothing waits on the wall clock except the host's wait for UDP replies
(bounded), so runs repeat.
"""

from __future__ import annotations

import contextlib
import queue
import subprocess
import tempfile
import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from pascal.build import PascalError
from pascal.dispatch import Dispatcher, number, unhex


class Datagram(NamedTuple):
    """A datagram the script sent, and where to (IPv4 address, UDP port)."""

    ip: str
    port: int
    data: bytes


@dataclass
class Outcome:
    """What one Control call did."""

    calls: int = 0  # calls of the sim's functions
    log: list[str] = field(default_factory=list)  # WriteLn lines
    sent: list[Datagram] = field(default_factory=list)
    received: list[bytes] = field(default_factory=list)  # datagrams read before the call
    missing: int = 0  # replies the host waited for in vain
    error: str | None = None  # the exception that stopped the script


class Host:
    """A compiled script host (`pascal.build.compile_script`) in lock-step.

    `udp` = (address, port) binds the script socket there (port 0: any free one; None: no
    socket, as SimTwo with "UDP Connect" unticked); `udp_wait` (s) bounds the wait for the
    replies to the datagrams of the host's last three calls (its `OwedCalls`). `constants`
    are what GetSceneConstant reads.
    `timeout` (s) bounds one Control call beyond its UDP wait: a script that loops for ever
    is stopped.
    """

    def __init__(
        self,
        binary: Path,
        *,
        period: float,
        dt: float,
        constants: Mapping[str, float] | None = None,
        udp: tuple[str, int] | None = ("127.0.0.1", 9808),
        udp_wait: float = 2.0,
        seed: int = 0,
        timeout: float = 30.0,
    ) -> None:
        # a call may also wait that long for its replies
        self.timeout = timeout + (udp_wait if udp is not None else 0.0)
        self.udp_port: int | None = None
        # stderr to a file: a pipe nobody reads could fill and block the host; closed in close()
        self._err = tempfile.TemporaryFile()  # noqa: SIM115
        self._proc = subprocess.Popen([str(binary)], stdin=subprocess.PIPE,
                                      stdout=subprocess.PIPE, stderr=self._err,
                                      text=True, encoding="latin-1", bufsize=1)  # fmt: skip
        self._lines: queue.Queue[str | None] = queue.Queue()
        # A thread reads the host's output, so that a hung script cannot hang the sim.
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        setup = [f"period {number(period)}", f"dt {number(dt)}", f"seed {int(seed)}"]
        if udp is not None:
            setup.append(f"udp {udp[0]} {int(udp[1])} {round(udp_wait * 1000)}")
        for name, value in (constants or {}).items():
            setup.append(f"const {_word(name)} {number(value)}")
        try:
            self._send([*setup, "go"])
            for line in self._until("ready"):
                if line.startswith("udp "):
                    self.udp_port = int(line.split()[2])
        except PascalError:
            self.close()
            raise

    def control(self, dispatcher: Dispatcher, t: float) -> Outcome:
        """Run one Control call (Initialize first, on the first) at simulated time `t` (s,
        GetTickCount's clock), answering the script's calls of the sim's functions with
        `dispatcher`."""
        self._send([f"step {number(t)}"])
        out = Outcome()
        before = dispatcher.calls
        for line in self._until("done", dispatcher):
            kind, _, rest = line.partition(" ")
            words = rest.split()
            if kind == "log":
                out.log.append(unhex(words[0]).decode("latin-1"))
            elif kind == "sent":
                out.sent.append(Datagram(words[0], int(words[1]), unhex(words[2])))
            elif kind == "recv":
                out.received.append(unhex(words[0]))
            elif kind == "missing":
                out.missing = int(words[0])
            elif kind == "error":
                out.error = unhex(words[0]).decode("latin-1")
            else:
                raise PascalError(f"the script host said {line!r}")
        out.calls = dispatcher.calls - before
        return out

    def close(self) -> None:
        """Stop the host (it ends at "quit" or at the end of its input)."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write("quit\n")
                self._proc.stdin.close()
                self._proc.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
        self._reader.join(timeout=5)
        # A host that died leaves unsent bytes behind, and closing flushes them again.
        with contextlib.suppress(OSError):
            self._proc.stdin.close()
        self._proc.stdout.close()
        self._err.close()

    def __enter__(self) -> Host:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _read(self) -> None:
        for line in self._proc.stdout:
            self._lines.put(line.rstrip("\n"))
        self._lines.put(None)

    def _send(self, lines: list[str]) -> None:
        try:
            self._proc.stdin.write("\n".join(lines) + "\n")
            self._proc.stdin.flush()
        except OSError as e:
            raise PascalError(f"the script host has stopped: {self._stderr()}") from e

    def _until(self, end: str, dispatcher: Dispatcher | None = None) -> list[str]:
        """The host's lines up to `end`, answering its calls with `dispatcher`; PascalError
        when it fails, exits or hangs."""
        got = []
        while True:
            try:
                line = self._lines.get(timeout=self.timeout)
            except queue.Empty:
                self._proc.kill()
                self._proc.wait()
                raise PascalError(f"the script did not return within {self.timeout:g} s "
                                  "(an endless loop?): stopped it") from None  # fmt: skip
            if line is None:
                raise PascalError(f"the script host exited: {self._stderr()}")
            if line.startswith("fatal "):
                raise PascalError(f"the script host: {unhex(line[6:]).decode('latin-1')}")
            if line == end:
                return got
            if line.startswith("call ") and dispatcher is not None:
                _, name, *words = line.split(" ")
                self._send([dispatcher.call(name, words)])
                continue
            got.append(line)

    def _stderr(self) -> str:
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
        self._err.seek(0)
        text = self._err.read().decode("latin-1").strip()
        return f"exit status {self._proc.returncode}" + (f": {text}" if text else "")


def _word(name: str) -> str:
    """A constant's name as one word of the link."""
    if not name or any(c.isspace() for c in name):
        raise PascalError(f"the name {name!r} cannot be passed to the script host")
    return name
