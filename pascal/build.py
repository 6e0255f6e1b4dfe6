"""Compile a SimTwo script, unchanged, into a headless host program with Free Pascal.

The script is copied beside the host's sources as ``control.pas`` and included by
``host/host.pas`` after SimTwo's hidden header; the unit ``host/simtwohost.pas`` supplies the
SimTwo functions. Binaries are cached, keyed by the script's content, the host's sources and
the compiler's version, so a script is compiled once.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

from pascal.funclist import declared_names

HOST_DIR = Path(__file__).resolve().parent / "host"
SCRIPTS_DIR = Path(__file__).resolve().parent / "scripts"
SHIPPED = {"route": SCRIPTS_DIR / "route.pas", "query": SCRIPTS_DIR / "query.pas"}
INSTALL_HINT = (
    "install Free Pascal: `sudo apt-get install fp-compiler fp-units-base fp-units-fcl` "
    "(Debian, Ubuntu), `brew install fpc` (macOS), or https://www.freepascal.org/download.html"
)
_INCLUDED = "control.pas"
# fpc's messages: "control.pas(12,5) Error: Identifier not found "Foo""
_MESSAGE = re.compile(r"^(?P<file>[\w.]+)\((?P<line>\d+)(?:,(?P<col>\d+))?\) "
                      r"(?P<kind>Error|Fatal): (?P<text>.*)$")  # fmt: skip
_NOT_FOUND = re.compile(r'Identifier not found "(?P<name>\w+)"')


class PascalError(RuntimeError):
    """A script that cannot be compiled or run; the message names the file and line."""


def script_path(name: str | os.PathLike) -> Path:
    """A script file, or a shipped script by name (``route``, ``query``)."""
    if str(name) in SHIPPED:
        return SHIPPED[str(name)]
    path = Path(name)
    if not path.is_file():
        raise PascalError(f"{path}: no such script (shipped scripts: {', '.join(SHIPPED)})")
    return path


def find_fpc() -> str:
    """The Free Pascal compiler on the PATH; PascalError saying how to install it if none."""
    fpc = shutil.which("fpc")
    if fpc is None:
        raise PascalError(f"the Free Pascal compiler (fpc) is not on the PATH: {INSTALL_HINT}")
    return fpc


def cache_dir() -> Path:
    """Where compiled hosts are kept: $SIMTWO_BRIDGE_CACHE/pascal, else
    $XDG_CACHE_HOME (or ~/.cache)/simtwo-bridge/pascal."""
    if os.environ.get("SIMTWO_BRIDGE_CACHE"):
        return Path(os.environ["SIMTWO_BRIDGE_CACHE"]) / "pascal"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "simtwo-bridge" / "pascal"


def compile_script(script: str | os.PathLike, cache: Path | None = None) -> Path:
    """The host binary running `script` (compiled now, or taken from the cache).

    Raises PascalError with fpc's errors mapped to the script's lines; an identifier the
    script uses but neither declares nor gets from the host is named as such.
    """
    script = script_path(script)
    fpc = find_fpc()
    try:
        source = script.read_bytes()
    except OSError as e:
        raise PascalError(f"{script}: cannot read: {e.strerror}") from e
    version = subprocess.run([fpc, "-iV"], capture_output=True, text=True).stdout.strip()
    key = hashlib.sha256(source)
    for part in sorted(HOST_DIR.glob("*.pas")):
        key.update(part.name.encode() + b"\0" + part.read_bytes())
    key.update(version.encode())
    folder = (cache or cache_dir()) / key.hexdigest()[:20]
    binary = folder / "host"
    if binary.is_file():
        return binary
    folder.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder.parent) as tmp:
        work = Path(tmp)
        for part in HOST_DIR.glob("*.pas"):
            shutil.copy(part, work / part.name)
        (work / _INCLUDED).write_bytes(source)
        # -ve: errors only (a script's unused-variable notes are not ours to print). No -Cr:
        # PascalScript converts between integer types without a check (SimTwo's own
        # RobotFactoryLite2022 script puts negative encoder counts in a LongWord), and FPC's
        # range checks cannot check array bounds without checking those conversions too.
        flags = ["-O2", "-ve", f"-FE{work}"]
        if "initialize" in declared_names(source.decode("latin-1")):
            flags.append("-dSCRIPT_HAS_INITIALIZE")
        run = subprocess.run([fpc, *flags, "host.pas"], cwd=work, capture_output=True,
                             text=True)  # fmt: skip
        if run.returncode != 0 or not (work / "host").is_file():
            raise PascalError(_explain(script, run.stdout + run.stderr))
        folder.mkdir(exist_ok=True)
        staged = folder / f"host.{os.getpid()}"
        shutil.move(work / "host", staged)
        os.replace(staged, binary)  # atomic: a concurrent compile of the same key is identical
    return binary


def _explain(script: Path, output: str) -> str:
    """fpc's error lines as ``SCRIPT:LINE:COL: message``, unknown identifiers explained."""
    errors = []
    for line in output.splitlines():
        m = _MESSAGE.match(line.strip())
        if m is None:
            continue
        text = m["text"]
        if text.startswith(("There were", "Compilation aborted")):
            continue
        where = f"{script}:{m['line']}:{m['col'] or 1}" if m["file"] == _INCLUDED else m["file"]
        unknown = _NOT_FOUND.search(text)
        if unknown is not None and m["file"] != _INCLUDED and unknown["name"] == "Control":
            errors.append(f"{script}: no procedure Control: SimTwo calls it every script period")
            continue
        if unknown is not None and m["file"] == _INCLUDED:
            text = (
                f"{unknown['name']} is neither declared in the script nor one of the SimTwo "
                "functions the headless host provides (pascal/host/*.pas)"
            )
        errors.append(f"{where}: {text}")
    if not errors:
        tail = "\n".join(output.strip().splitlines()[-10:])
        return f"{script}: fpc failed:\n{tail}"
    return f"{script}: does not compile:\n" + "\n".join(errors)
