"""SimTwo's spreadsheet (``Sheets.pas``): ``SetRCValue``, ``GetRCValue``, ``GetRCText``,
``RCButtonPressed``, ``ClearButtons`` and the matrix ranges, kept in memory.

A cell's text decides its kind, as SimTwo parses it: ``=expr`` is a formula (SimTwo's
expression syntax, with ``RC(r, c)`` for another cell's value), ``[caption]`` is a button
(value 0 until pressed), anything else is text whose value is the number it reads as, else 0.
The sheet starts from the scene folder's ``Global.S2Sheet`` when there is one. Headless, a
button is pressed only by `press` (``pascal run --press``). Every change is recorded with its
simulated time (`history`), so a run can write the sheet out.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from lxml import etree

from scenes.expressions import ExpressionError, evaluate
from sim.api.base import APIBase, ScriptError
from sim.api.records import Matrix

SHEET_FILE = "Global.S2Sheet"
_RC = re.compile(r"\bRC\s*\(\s*(-?\d+)\s*,\s*(-?\d+)\s*\)", re.IGNORECASE)


@dataclass
class Cell:
    """A sheet cell: its text as set, its value, whether it is a button, its colour."""

    text: str = ""
    value: float = 0.0
    button: bool = False
    back_color: int | None = None  # TColor ($BBGGRR), None: the sheet's


class Sheet:
    """Cells by (row, column), both from 0 as SimTwo's grid numbers them."""

    def __init__(self) -> None:
        self.cells: dict[tuple[int, int], Cell] = {}
        self.history: list[tuple[float, int, int, str]] = []  # (t s, row, col, text)

    def cell(self, r: int, c: int) -> Cell:
        return self.cells.get((r, c), Cell())

    def set(self, r: int, c: int, text: str, t: float) -> None:
        """Set a cell's text as SimTwo's ParseText does (no change when the text is the
        same: a button keeps its presses)."""
        old = self.cells.get((r, c))
        if old is not None and old.text == text:
            return
        cell = Cell(text=text, back_color=old.back_color if old else None)
        s = text.strip()
        if _formula_of(s) is not None:
            cell.value = self._evaluate(_formula_of(s))
        elif len(s) >= 2 and s[0] == "[" and s[-1] == "]":
            cell.button = True
        else:
            cell.value = _number(s)
        self.cells[(r, c)] = cell
        self.history.append((t, r, c, text))

    def refresh(self) -> None:
        """Recompute every formula (SimTwo recomputes in dependency order; here, twice in
        cell order, which settles chains of two)."""
        for _ in range(2):
            for cell in self.cells.values():
                expression = _formula_of(cell.text.strip())
                if expression is not None:
                    cell.value = self._evaluate(expression)

    def _evaluate(self, expression: str) -> float:
        text = _RC.sub(lambda m: repr(self.cell(int(m[1]), int(m[2])).value), expression)
        try:
            return evaluate(text)
        except ExpressionError:
            return 0.0

    def press(self, r: int, c: int) -> None:
        """A click on the button at (r, c), as SimTwo's grid counts it; ignored elsewhere."""
        cell = self.cells.get((r, c))
        if cell is not None and cell.button:
            cell.value += 1

    def load(self, path: str) -> None:
        """Cells of a SimTwo ``.S2Sheet`` file (``<sheet><cells><cell r c text/>``)."""
        root = etree.parse(path).getroot()
        for el in root.iter("cell"):
            try:
                r, c = int(el.get("r", "-1")), int(el.get("c", "-1"))
            except ValueError:
                continue
            if r >= 0 and c >= 0:
                self.set(r, c, el.get("text", ""), 0.0)
        self.history.clear()

    def last_state(self) -> list[tuple[int, int, str]]:
        """(row, col, text) of every cell with text, by row then column."""
        return [(r, c, cell.text) for (r, c), cell in sorted(self.cells.items()) if cell.text]


def _formula_of(s: str) -> str | None:
    """The expression of a formula cell's (stripped) text ``=expr``, else None."""
    return s[1:] if s.startswith("=") and len(s) > 1 else None


def _number(s: str) -> float:
    try:
        return float(s)
    except ValueError:
        return 0.0


class SheetAPI(APIBase):
    """The sheet functions; the sheet itself is `self.sheet`."""

    def _setup_sheet(self) -> None:
        self.sheet = Sheet()
        path = self.scene.folder / SHEET_FILE
        if path.is_file():
            try:
                self.sheet.load(str(path))
            except etree.XMLSyntaxError as e:
                raise ValueError(f"{path}: not a SimTwo sheet: {e}") from e

    def SetRCValue(self, r: int, c: int, s: str) -> None:
        """Set cell (r, c)'s text: a number, ``=formula`` or ``[button]``."""
        self.sheet.set(r, c, s, self.time)

    def GetRCValue(self, r: int, c: int) -> float:
        """Cell (r, c)'s value: its number, its formula's result, or 0."""
        return self.sheet.cell(r, c).value

    def GetRCText(self, r: int, c: int) -> str:
        """Cell (r, c)'s text as set."""
        return self.sheet.cell(r, c).text

    def RCButtonPressed(self, r: int, c: int) -> bool:
        """Whether the button at (r, c) was pressed since the last call; the press is used up."""
        cell = self.sheet.cells.get((r, c))
        if cell is None or not cell.button or cell.value <= 0:
            return False
        cell.value = 0.0
        return True

    def ClearButtons(self) -> None:
        """Forget every press not yet read."""
        for cell in self.sheet.cells.values():
            if cell.button:
                cell.value = 0.0

    def RefreshSheets(self) -> None:
        """Recompute every formula of the sheet."""
        self.sheet.refresh()

    def RangeToMatrix(self, r: int, c: int, rows: int, cols: int) -> Matrix:
        """The values of the `rows` × `cols` block whose top-left cell is (r, c)."""
        if rows < 0 or cols < 0:
            raise ScriptError(f"RangeToMatrix: a {rows}×{cols} range")
        return np.array(
            [[self.sheet.cell(r + i, c + j).value for j in range(cols)] for i in range(rows)],
            dtype=float,
        ).reshape(rows, cols)

    def MatrixToRange(self, r: int, c: int, M: Matrix) -> None:
        """Write M's values into the block whose top-left cell is (r, c), as ``%g``."""
        self.MatrixToRangeF(r, c, M, "%g")

    def MatrixToRangeF(self, r: int, c: int, M: Matrix, FormatString: str) -> None:
        """Write M's values into the block at (r, c), each formatted by `FormatString`
        (SimTwo's Format: ``%g``, ``%.3f``, ``%d``…)."""
        for (i, j), v in np.ndenumerate(np.atleast_2d(M)):
            self.sheet.set(r + i, c + j, _format(FormatString, float(v)), self.time)

    def SetRCBackColor(self, r: int, c: int, newColor: int) -> None:
        """A cell's background colour (TColor, $BBGGRR): kept, shown in the written sheet."""
        cell = self.sheet.cells.setdefault((r, c), Cell())
        cell.back_color = newColor


def _format(fmt: str, v: float) -> str:
    """Pascal's Format for one number: %g as FPC writes it, %d of the rounded value."""
    if re.search(r"%[-\d.]*d", fmt):
        return fmt.replace(re.search(r"%[-\d.]*d", fmt)[0], str(round(v)), 1)
    try:
        return fmt % v
    except (TypeError, ValueError):
        return repr(v)
