"""SimTwo's A* path planner (``AStar.pas``: ``SetupAStarMap``, ``CalcAStarPath``…)."""

from __future__ import annotations

from sim.api.base import APIBase, ScriptError
from sim.api.records import TPoint

_ABSENT = "A* path planning is not available headless (docs/pascal.md)"


class PlanningAPI(APIBase):
    """The A* functions: a script that calls one stops with a message saying so."""

    def ClearAStarMap(self) -> None:
        raise ScriptError(f"ClearAStarMap: {_ABSENT}")

    def SetupAStarMap(self, xi: int, yi: int, xt: int, yt: int, nEucliDistK: float) -> None:
        raise ScriptError(f"SetupAStarMap: {_ABSENT}")

    def AddAStarObstacleCircle(self, xc: float, yc: float, r: float) -> None:
        raise ScriptError(f"AddAStarObstacleCircle: {_ABSENT}")

    def AddAStarObstacleRect(self, xi: float, yi: float, xf: float, yf: float) -> None:
        raise ScriptError(f"AddAStarObstacleRect: {_ABSENT}")

    def CalcAStarPath(self) -> None:
        raise ScriptError(f"CalcAStarPath: {_ABSENT}")

    def GetAStarPathPoint(self, i: int) -> TPoint:
        raise ScriptError(f"GetAStarPathPoint: {_ABSENT}")

    def GetAStarPathCount(self) -> int:
        raise ScriptError(f"GetAStarPathCount: {_ABSENT}")
