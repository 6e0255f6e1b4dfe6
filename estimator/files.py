"""Files every part of the estimator writes or checks: content hashes, JSON descriptions of a
directory (datasets, models, baselines), and writes that leave the old file whole until the
new one is complete."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any


def file_sha256(path: Path) -> str:
    """Content hash of a file (weights, manifests), read in 1 MiB chunks."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@contextlib.contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """A temporary path beside `path` (its name + ".tmp") to write to; renamed over `path`
    when the block ends without an error, so a reader never sees a half-written file."""
    tmp = path.with_name(path.name + ".tmp")
    yield tmp
    os.replace(tmp, path)


def write_json(path: Path, obj: Any, *, allow_nan: bool = True) -> None:
    """Write `obj` as indented JSON to `path`, atomically (`replacing`)."""
    with replacing(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, allow_nan=allow_nan) + "\n")


def read_description(
    path: Path, kind: str, version: int, error: type[ValueError], what: str
) -> dict[str, Any]:
    """A directory's JSON description, checked for its "kind" and "format"; `error` (naming
    the file) when it is missing, unreadable or another kind. `what`: the directory's kind."""
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise error(f"{path}: missing; {path.parent} is not a {what}") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise error(f"{path}: not readable as JSON: {e}") from e
    if not isinstance(d, dict) or d.get("kind") != kind:
        raise error(f'{path}: not a {kind} (no "kind": "{kind}")')
    if d.get("format") != version:
        raise error(f"{path}: format {d.get('format')!r}, expected {version}")
    return d
