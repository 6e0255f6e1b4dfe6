"""Errors and warnings of the SimTwo scene loader."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

WarningKind = Literal["missing-file", "unknown-tag", "expression", "xml", "ignored", "limit"]


class SceneError(Exception):
    """A scene that cannot be loaded at all (malformed XML, no scene.xml, a DTD).

    The message starts with ``file:line:`` where the line is known.
    """


@dataclass(frozen=True, slots=True)
class SceneWarning:
    """Something SimTwo tolerates and goes on after; kept on ``Scene.warnings``.

    file: path of the XML file concerned, relative to the scene folder where possible.
    line: 1-based line in that file, or None where the whole file is concerned.
    """

    kind: WarningKind
    message: str
    file: str
    line: int | None = None

    def __str__(self) -> str:
        where = self.file if self.line is None else f"{self.file}:{self.line}"
        return f"{where}: {self.message}"
