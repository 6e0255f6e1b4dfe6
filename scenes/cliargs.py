"""What every command of the command line shares: value types whose errors name their flag,
the help layout (defaults stated, examples kept as written) and the usage error.

Exit codes: 0 success; 1 a failure at run time (a file that cannot be read, a malformed
scene, a corrupt model); 2 a usage error (argparse's own, or `UsageError`: options that
cannot go together, a value that makes no sense); 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(Exception):
    """The command line asks for something that cannot be done as asked (exit status 2)."""


class HelpFormatter(argparse.HelpFormatter):
    """argparse's layout, with each option's default appended where its help does not say it,
    and an epilog (the examples) printed line by line as written."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or default is None
            or default is False  # a flag (store_true); 0 is a default worth showing
            or default is argparse.SUPPRESS
            or (isinstance(default, (list, tuple)) and not default)  # repeatable, none given
            or isinstance(action, (argparse._HelpAction, argparse._VersionAction))
            or not (action.option_strings or action.nargs in ("?", "*"))
        ):
            return text
        shown = " ".join(map(str, default)) if isinstance(default, (list, tuple)) else default
        return f"{text} (default: {_escape(str(shown))})"

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose subcommands share its `HelpFormatter`."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)


def examples(*lines: str) -> str:
    """An epilog of example command lines (without the program name, which is added)."""
    return "examples:\n" + "".join(f"  simtwo-bridge {line}\n" for line in lines)


def _escape(text: str) -> str:
    return text.replace("%", "%%")


def _number(kind: Callable[[str], float], test: Callable[[float], bool], what: str):
    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not test(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text}")
        return value

    parse.__name__ = what  # argparse names the type in some messages
    return parse


positive_int = _number(int, lambda v: v > 0, "a positive integer")
non_negative_int = _number(int, lambda v: v >= 0, "an integer ≥ 0")
positive_float = _number(float, lambda v: v > 0, "a positive number")
non_negative_float = _number(float, lambda v: v >= 0, "a number ≥ 0")


def output_file(*suffixes: str) -> Callable[[str], Path]:
    """An argparse type for a file to write: refuses a folder (an existing one, or a path
    ending in a separator) and a name without one of `suffixes` (lower-case, with the dot),
    before any work is done."""
    allowed: Sequence[str] = tuple(s.lower() for s in suffixes)

    def parse(text: str) -> Path:
        path = Path(text)
        if text.endswith(("/", os.sep)) or path.is_dir():
            raise argparse.ArgumentTypeError(
                f"{text} is a folder; give a file name ending in {', '.join(allowed)}"
            )
        if path.suffix.lower() not in allowed:
            raise argparse.ArgumentTypeError(
                f"{text}: unknown extension {path.suffix or '(none)'}; use {', '.join(allowed)}"
            )
        return path

    parse.__name__ = "file name"
    return parse


_DURATION = re.compile(r"(?:(\d+(?:\.\d+)?)h)?(?:(\d+(?:\.\d+)?)m(?:in)?)?(?:(\d+(?:\.\d+)?)s)?")


def duration(text: str) -> float:
    """An argparse type for a length of time, in seconds: ``90m``, ``2h``, ``1h30m``,
    ``45s``, ``1.5h``, or a bare number of seconds; refuses zero and other spellings."""
    spelled = text.strip().lower().replace(" ", "")
    try:
        seconds = float(spelled)
    except ValueError:
        match = _DURATION.fullmatch(spelled)
        if not spelled or match is None:
            raise argparse.ArgumentTypeError(
                f"expected a duration such as 90m, 2h, 1h30m or 45s, got {text!r}"
            ) from None
        h, m, s = (float(g) if g else 0.0 for g in match.groups())
        seconds = 3600 * h + 60 * m + s
    if not (seconds > 0 and math.isfinite(seconds)):
        raise argparse.ArgumentTypeError(f"expected a duration longer than zero, got {text!r}")
    return seconds


def duration_text(seconds: float) -> str:
    """A length of time for people: ``45 s``, ``12 min``, ``1 h 30 min``."""
    if seconds < 90:
        return f"{max(seconds, 1):.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 90 else f"{minutes // 60} h {minutes % 60:02d} min"
