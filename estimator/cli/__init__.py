"""The estimator's commands: ``collect`` and ``dataset`` (`datasets`), ``train``,
``evaluate``, ``predict``, ``export`` and ``compare`` (`models`), ``fit`` (`fit`).

A problem with the command line found after parsing (options that do not go together, an
option that contradicts the --init model's architecture) raises `UsageError` (exit status 2);
a failure at run time (a file that cannot be read, a dataset of another collection) raises
as it comes (exit status 1). May import every part of the estimator, and scenes."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from estimator.evaluation.compare import RouteDriver


def add_commands(
    sub: argparse._SubParsersAction, *, route_driver: RouteDriver | None = None
) -> None:
    """Register the estimator's commands on the main parser's subcommands. `route_driver`
    drives ``compare --route`` in a sim (the estimator has none of its own)."""
    from estimator.cli import datasets, fit, models

    datasets.add_commands(sub)
    models.add_commands(sub, route_driver)
    fit.add_commands(sub)


def chatter(args: argparse.Namespace) -> Callable[[str], None]:
    """Where a command's progress lines go: stdout; stderr beside --json's output; nowhere
    with --quiet."""
    if args.quiet:
        return lambda _: None
    return partial(print, file=sys.stderr) if getattr(args, "json", False) else print
