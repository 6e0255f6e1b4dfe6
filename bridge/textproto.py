"""SimTwo's UDP text convention: name / value / blank-line triples (spec §4.4).

A SimTwo script builds a TStringList, adds for each value its name, the value
(``format('%.6g', [v])`` or ``format('%d', [i])``) and an empty line, and sends ``.Text``:
every line ends with CR LF. The receiving script splits on CR, LF or CR LF, looks each name up
case-insensitively and takes the line after it; the first match wins. This module reads and
writes that form strictly: names are identifiers, values are decimal numbers with a ``.``
separator (or, for ``error``, one line of text), and anything else is a `ProtocolError` that
says what is wrong.
"""

from __future__ import annotations

import math
import re

MAX_DATAGRAM = 1500  # bytes: SimTwo's own TUDPBuffer limit; a request is far smaller
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_TEXT = re.compile(r"[\t\r\n\x20-\x7e]*")  # printable ASCII and line ends


class ProtocolError(ValueError):
    """A datagram or message that breaks the wire format; the text says where.

    `seq` is the request's sequence number when it could be read before the fault, so that
    an error reply can echo it.
    """

    seq: int | None = None


def is_text(data: bytes) -> bool:
    """True when `data` is printable ASCII with line ends: something a script could send."""
    try:
        return _TEXT.fullmatch(data.decode("ascii")) is not None
    except UnicodeDecodeError:
        return False


def decode(data: bytes) -> dict[str, str]:
    """The fields of one datagram: lower-cased name → value text (stripped), in order.

    Blank lines between pairs are optional (SimTwo's reader ignores them); a repeated name
    keeps its first value, as SimTwo's ``IndexOf`` does.
    """
    if len(data) > MAX_DATAGRAM:
        raise ProtocolError(f"datagram of {len(data)} bytes, more than {MAX_DATAGRAM}")
    if not is_text(data):
        raise ProtocolError("datagram is not text (printable ASCII lines)")
    lines = [line.strip(" \t") for line in data.decode("ascii").splitlines()]
    fields: dict[str, str] = {}
    i = 0
    while i < len(lines):
        name = lines[i]
        if not name:
            i += 1
            continue
        if not _NAME.fullmatch(name):
            raise ProtocolError(f"line {i + 1}: {name[:40]!r} is not a field name")
        if i + 1 >= len(lines) or not lines[i + 1]:
            raise ProtocolError(f"line {i + 1}: field {name!r} has no value on the next line")
        fields.setdefault(name.lower(), lines[i + 1])
        i += 2
    if not fields:
        raise ProtocolError("datagram holds no fields")
    return fields


def number(fields: dict[str, str], name: str) -> float:
    """Field `name` as a finite float; a ProtocolError names the field otherwise."""
    text = _field(fields, name)
    if not _NUMBER.fullmatch(text):
        hint = "; use '.' as the decimal separator" if "," in text else ""
        raise ProtocolError(f"field {name!r}: {text[:40]!r} is not a decimal number{hint}")
    value = float(text)
    if not math.isfinite(value):  # an exponent past float range, e.g. 1e999
        raise ProtocolError(f"field {name!r}: {text[:40]!r} is not finite")
    return value


def integer(fields: dict[str, str], name: str) -> int:
    """Field `name` as an int (``%d`` form); a ProtocolError names the field otherwise."""
    text = _field(fields, name)
    if not _INTEGER.fullmatch(text) or len(text) > 20:
        raise ProtocolError(f"field {name!r}: {text[:40]!r} is not an integer")
    return int(text)


def _field(fields: dict[str, str], name: str) -> str:
    if name not in fields:
        raise ProtocolError(f"missing field {name!r}")
    return fields[name]


def format_number(value: float | int) -> str:
    """A value as SimTwo writes it: ints with ``%d``, floats with ``%.6g``."""
    if isinstance(value, bool | int):
        return str(int(value))
    return f"{value:.6g}"


def encode(fields: dict[str, float | int | str]) -> bytes:
    """One datagram of name CR LF value CR LF CR LF for each field, as TStringList.Text.

    Numbers are written as SimTwo's scripts write them; strings must be one line of
    printable text (line breaks are replaced by spaces so the layout survives).
    """
    out = []
    for name, value in fields.items():
        if not _NAME.fullmatch(name):
            raise ValueError(f"{name!r} is not a field name")
        if isinstance(value, str):
            text = "".join(c if " " <= c <= "~" else "?" for c in " ".join(value.split())) or "-"
        else:
            text = format_number(value)
        out.append(f"{name}\r\n{text}\r\n\r\n")
    return "".join(out).encode("ascii")
