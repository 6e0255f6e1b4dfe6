"""SimTwo's utilities for Python controllers: the script period, WriteLn, and the angle
helpers of ``Utils.pas`` (the Pascal host has its own, in Pascal)."""

from __future__ import annotations

import logging
import math

from scenes.transforms import diff_angle, normalize_angle
from sim.api.base import APIBase

log = logging.getLogger("simtwo.script")


class UtilitiesAPI(APIBase):
    """ScriptPeriod, WriteLn and the pure helpers."""

    def _setup_utilities(self) -> None:
        self.lines: list[str] = []

    def ScriptPeriod(self) -> float:
        """The script period, s."""
        return self._period

    def WriteLn(self, S: str) -> None:
        """A line for the script's output."""
        self.lines.append(str(S))
        log.info("%s", S)

    @staticmethod
    def NormalizeAngle(ang: float) -> float:
        """`ang` wrapped to [−π, π) (SimTwo's Utils: ±π give −π)."""
        return normalize_angle(ang)

    @staticmethod
    def DiffAngle(a1: float, a2: float) -> float:
        """a1 − a2 wrapped to [−π, π] (SimTwo's Utils: DiffAngle(π, 0) = π,
        DiffAngle(0, π) = −π)."""
        return diff_angle(a1, a2)

    @staticmethod
    def ATan2(y: float, x: float) -> float:
        """The angle of (x, y), rad, in (−π, π]."""
        return math.atan2(y, x)

    @staticmethod
    def Sat(a: float, limit: float) -> float:
        """`a` clamped to ±limit."""
        return max(-limit, min(limit, a))

    @staticmethod
    def Dist(x: float, y: float) -> float:
        """√(x² + y²), in the unit of x and y."""
        return math.hypot(x, y)

    @staticmethod
    def Sign(a: float) -> float:
        """1 for a ≥ 0, −1 below (SimTwo's Sign(0) is 1)."""
        return 1.0 if a >= 0 else -1.0
