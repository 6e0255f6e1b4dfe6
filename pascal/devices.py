"""The headless stand-ins for what a SimTwo user drives a script with: held keys
(``--keys``), sheet button presses (``--press``) and the serial port (``--serial``).

Key names are the ``VK_*`` constants the host declares (``host/simtwogui.pas``), so a key
that compiles in a script can be named on the command line. The serial port is a file (its
bytes are received at the first read) or a pseudo-terminal (POSIX; ``--serial pty``) whose
other end a program such as an Arduino emulator opens.
"""

from __future__ import annotations

import contextlib
import os
import re
from pathlib import Path

from pascal.build import HOST_DIR, PascalError

_VK = re.compile(r"^\s*VK_(\w+)\s*=\s*\$([0-9A-Fa-f]+)\s*;", re.MULTILINE)


def key_codes() -> dict[str, int]:
    """SimTwo's virtual-key names (upper case, without ``VK_``) and their codes; letters and
    digits are their ASCII codes, as scripts test them (``KeyPressed(Ord('A'))``)."""
    text = (HOST_DIR / "simtwogui.pas").read_text(encoding="latin-1")
    codes = {m[1].upper(): int(m[2], 16) for m in _VK.finditer(text)}
    codes.update({c: ord(c) for c in "ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789"})
    return codes


def parse_keys(items: list[str]) -> list[tuple[float, frozenset[int]]]:
    """``T=KEY[+KEY...]`` items (T in simulated seconds; nothing after '=': no key) as a
    timeline of held key codes; PascalError naming a bad item or key."""
    codes = key_codes()
    timeline = []
    for item in items:
        when, sep, names = item.partition("=")
        try:
            t = float(when)
        except ValueError:
            t = -1.0
        if not sep or t < 0:
            raise PascalError(f"--keys {item!r}: use T=KEY (T in s, e.g. 2.5=UP or 4=UP+LEFT)")
        held = set()
        for name in filter(None, (n.strip().upper() for n in names.split("+"))):
            name = name.removeprefix("VK_")
            if name not in codes:
                raise PascalError(f"--keys {item!r}: no key VK_{name} (keys: UP, LEFT, SPACE, "
                                  "F1, … as SimTwo's VK_ names; A…Z and 0…9)")  # fmt: skip
            held.add(codes[name])
        timeline.append((t, frozenset(held)))
    return timeline


def parse_presses(items: list[str]) -> list[tuple[float, int, int]]:
    """``T=ROW,COL`` items as (t s, row, col) presses of sheet buttons, in time order."""
    out = []
    for item in items:
        m = re.fullmatch(r"\s*([\d.]+)\s*=\s*(\d+)\s*,\s*(\d+)\s*", item)
        if m is None:
            raise PascalError(f"--press {item!r}: use T=ROW,COL (e.g. 1.0=11,3)")
        out.append((float(m[1]), int(m[2]), int(m[3])))
    return sorted(out)


class FilePort:
    """A serial port whose received bytes are a file's, all there at the first read."""

    def __init__(self, path: Path) -> None:
        try:
            self._pending = path.read_bytes()
        except OSError as e:
            raise PascalError(f"--serial {path}: cannot read: {e.strerror}") from e

    def read(self) -> bytes:
        data, self._pending = self._pending, b""
        return data

    def write(self, data: bytes) -> None:
        pass  # kept by the API (serial_out) and written with the run

    def close(self) -> None:
        pass


class PtyPort:
    """A pseudo-terminal: the script's end here, `name` the device a peer opens (POSIX)."""

    def __init__(self) -> None:
        import pty
        import tty

        self._master, slave = pty.openpty()
        tty.setraw(slave)
        self.name = os.ttyname(slave)
        self._slave = slave
        os.set_blocking(self._master, False)

    def read(self) -> bytes:
        chunks = []
        while True:
            try:
                chunk = os.read(self._master, 4096)
            except (BlockingIOError, OSError):
                break
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        # nobody reads the other end: a real port's bytes are lost too
        with contextlib.suppress(OSError):
            os.write(self._master, data)

    def close(self) -> None:
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def open_port(spec: str | None) -> FilePort | PtyPort | None:
    """The port ``--serial`` names: "pty", a file, or None."""
    if spec is None:
        return None
    if spec == "pty":
        return PtyPort()
    return FilePort(Path(spec))
