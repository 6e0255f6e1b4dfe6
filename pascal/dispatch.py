"""The calls a script host makes to the Python sim during a Control call (docs/pascal.md).

The host sends ``call NAME ARG...``; `Dispatcher` runs the `sim.simtwo_api.SimTwoAPI`
method of that name and answers ``ret VALUE...``, or ``err MESSAGE`` when the method raises
(the host raises it in the script, which stops it as SimTwo stops a script). Arguments and
results are converted by the method's annotations: numbers in decimal; strings, matrices and
records the script passes in hex; records returned as their fields in SimTwo's order.
Only SimTwo's names (CamelCase methods of the API) can be called.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.api.records import Matrix

_Converter = Callable[[str], Any]


def unhex(word: str) -> bytes:
    """One hex word of the link as bytes ("-": none)."""
    return b"" if word == "-" else bytes.fromhex(word)


def _unhex(word: str) -> str:
    return unhex(word).decode("latin-1")


def hex_text(text: str) -> str:
    """A string as one word of the link: its latin-1 bytes in hex, "-" when empty."""
    return text.encode("latin-1", "replace").hex().upper() or "-"


def number(value: float) -> str:
    """A number as one word of the link: the shortest text that reads back as the same double
    (``nan``, ``inf`` and ``-inf`` included)."""
    return repr(float(value))


def _matrix(text: str) -> np.ndarray:
    """``rows;cols;v00;v01;...`` (row-major) as a 2-D array."""
    parts = text.split(";")
    rows, cols = int(parts[0]), int(parts[1])
    values = [float(v) for v in parts[2:]]
    if len(values) != rows * cols:
        raise ValueError(f"a {rows}×{cols} matrix with {len(values)} values")
    return np.array(values, dtype=float).reshape(rows, cols)


def _record(cls: type) -> _Converter:
    types = typing.get_type_hints(cls)
    fields = [(f.name, _SCALARS[types[f.name]]) for f in dataclasses.fields(cls)]

    def convert(word: str) -> Any:
        parts = _unhex(word).split(";")
        return cls(**{name: conv(p) for (name, conv), p in zip(fields, parts, strict=True)})

    return convert


_SCALARS: dict[Any, _Converter] = {
    int: lambda w: int(float(w)),
    float: float,
    bool: lambda w: w not in ("0", "False", "false"),
}


def _argument(kind: Any) -> _Converter:
    if kind in _SCALARS:
        return _SCALARS[kind]
    if kind is str:
        return _unhex
    if kind is Matrix:
        return lambda w: _matrix(_unhex(w))
    if dataclasses.is_dataclass(kind):
        return _record(kind)
    raise TypeError(f"no link conversion for {kind!r}")


def encode(value: Any) -> list[str]:
    """A method's result as words of the link."""
    if value is None:
        return []
    if isinstance(value, bool | np.bool_):
        return ["1" if value else "0"]
    if isinstance(value, int | np.integer):
        return [str(int(value))]
    if isinstance(value, float | np.floating):
        return [number(value)]
    if isinstance(value, str):
        return [hex_text(value)]
    if isinstance(value, np.ndarray):
        m = np.atleast_2d(np.asarray(value, dtype=float))
        text = ";".join([str(m.shape[0]), str(m.shape[1]), *map(number, m.ravel())])
        return [hex_text(text)]
    if dataclasses.is_dataclass(value):
        return [w for f in dataclasses.fields(value) for w in encode(getattr(value, f.name))]
    raise TypeError(f"no link encoding for {type(value).__name__}")


class Dispatcher:
    """Answers a host's calls with the methods of `api` (a `SimTwoAPI`): only those named in
    `names` (default: every function the host's stubs call, `pascal.coverage.sim_functions`).
    `calls` counts the calls answered."""

    def __init__(self, api: object, names: frozenset[str] | None = None) -> None:
        from pascal.coverage import sim_functions

        self.api = api
        self.names = sim_functions() if names is None else names
        self.calls = 0
        self._methods: dict[str, tuple[Callable[..., Any], list[_Converter]]] = {}

    def _method(self, name: str) -> tuple[Callable[..., Any], list[_Converter]]:
        found = self._methods.get(name)
        if found is None:
            if name not in self.names or not hasattr(type(self.api), name):
                raise AttributeError(f"{name}: not a function of the sim's script API")
            method = getattr(self.api, name)
            hints = typing.get_type_hints(method)
            hints.pop("return", None)
            found = self._methods[name] = (method, [_argument(kind) for kind in hints.values()])
        return found

    def call(self, name: str, words: list[str]) -> str:
        """The answer line to ``call name words...``."""
        self.calls += 1
        try:
            method, converters = self._method(name)
            if len(words) != len(converters):
                raise TypeError(f"{name}: {len(words)} arguments for {len(converters)}")
            result = method(*(conv(w) for conv, w in zip(converters, words)))  # noqa: B905
            return " ".join(["ret", *encode(result)])
        except Exception as e:  # every failure stops the script, with its message
            message = str(e) if str(e).startswith(name) else f"{name}: {e}"
            return "err " + hex_text(message)
