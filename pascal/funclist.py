"""Which functions a script calls that SimTwo's script engine lacks.

SimTwo writes the signatures its engine registers to ``funclist.txt`` in a scene folder
(spec §4.6). A script that calls only those (and the language's own statements and types)
runs in SimTwo; one that uses anything Free Pascal offers beyond them compiles for the
headless host but not in SimTwo. This is a scan of identifiers, not a Pascal parser: names the
script declares (procedures, functions, variables, constants, parameters) and names after a
``.`` (methods, fields) are not calls.
"""

from __future__ import annotations

import re
from pathlib import Path

_SIGNATURE = re.compile(r"^\s*(?:function|procedure)\s+(\w+)", re.IGNORECASE)
_TOKEN = re.compile(
    r"(?P<comment>\{.*?\}|\(\*.*?\*\)|//[^\n]*)|(?P<string>'(?:[^']|'')*')"
    r"|(?P<number>\$[0-9A-Fa-f]+|#\$?[0-9A-Fa-f]+|\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)"
    r"|(?P<ident>[A-Za-z_]\w*)|(?P<assign>:=)"
    r"|(?P<punct>\S)",
    re.DOTALL,
)
# The language's words, and the types, constants and intrinsics (Ord, Chr, Succ, Pred)
# PascalScript knows without registering them, which funclist.txt does not list.
_WORDS = """
and array as begin break case const continue div do downto else end except exit false
finally for function goto if in is label mod nil not of or procedure program record repeat
result set shl shr string then to true try type until uses var while with xor
boolean byte cardinal char double extended int64 integer longint longword shortint single
smallint word ansistring widestring variant pchar tobject exception tstringlist tstrings
tstate2d tpoint3d taxisstate trgbacolor tmotorpars tmotorcontrollerpars tfrictiondef
taxispoint tudpbuffer matrix tpoint maxdim k
ord chr succ pred
"""
LANGUAGE = frozenset(_WORDS.split())


def funclist_names(path: str | Path) -> list[str]:
    """The functions and procedures of a funclist.txt, in its order and spelling."""
    lines = Path(path).read_text(encoding="latin-1").splitlines()
    names = [m[1] for m in map(_SIGNATURE.match, lines) if m]
    if not names:
        raise ValueError(f"{path}: no function or procedure signatures")
    return names


def read_funclist(path: str | Path) -> frozenset[str]:
    """The names (lower case) of the functions and procedures in a funclist.txt."""
    return frozenset(n.lower() for n in funclist_names(path))


def reads_constant(source: str, name: str) -> bool:
    """Whether the script names the scene constant `name` in a string (as in
    ``GetSceneConstant('BridgePort', 9810)``); comments do not count. Case-insensitive."""
    quoted = f"'{name.lower()}'"
    return any(kind == "string" and text.lower() == quoted for kind, text, _ in _tokens(source))


def _tokens(source: str) -> list[tuple[str, str, int]]:
    """(kind, text, line) of every token but comments and strings' contents."""
    out, line, at = [], 1, 0
    for m in _TOKEN.finditer(source):
        line += source.count("\n", at, m.start())
        at = m.start()
        if m.lastgroup != "comment":
            out.append((m.lastgroup, m.group(), line))
    return out


def declared_names(source: str) -> set[str]:
    """Names (lower case) the script declares: routines, and the identifiers of ``a, b: T``
    lists (variables, parameters, fields) and of ``Name = value`` in const and type sections."""
    toks = _tokens(source)
    names: set[str] = set()
    section = None
    for j, (kind, text, _) in enumerate(toks):
        low = text.lower()
        if kind == "ident" and low in ("const", "type", "var", "begin", "procedure", "function"):
            section = low
        if kind != "ident" or low in LANGUAGE:
            continue
        prev = toks[j - 1][1].lower() if j else ""
        nxt = toks[j + 1][1] if j + 1 < len(toks) else ""
        routine = prev in ("procedure", "function")
        constant = nxt == "=" and section in ("const", "type") and prev in (";", "const", "type")
        if routine or constant:
            names.add(low)
        elif nxt in (",", ":"):
            # a list "a, b, c: T" declares all its names; "f(a, b)" in a statement does not
            k = j
            while k + 2 < len(toks) and toks[k + 1][1] == "," and toks[k + 2][0] == "ident":
                k += 2
            if k + 1 < len(toks) and toks[k + 1][1] == ":":
                names.update(t[1].lower() for t in toks[j : k + 1 : 2])
    return names


def unknown_calls(source: str, funclist: frozenset[str]) -> list[tuple[str, int]]:
    """(name, first line) of each identifier the script uses that is neither declared in it,
    nor a word of the language, nor in `funclist`."""
    declared = declared_names(source)
    seen: dict[str, tuple[str, int]] = {}
    toks = _tokens(source)
    for j, (kind, text, line) in enumerate(toks):
        low = text.lower()
        if kind != "ident" or low in LANGUAGE or low in declared or low in funclist:
            continue
        if j and toks[j - 1][1] == ".":
            continue  # a method or a field
        seen.setdefault(low, (text, line))
    return sorted(seen.values(), key=lambda item: item[1])
