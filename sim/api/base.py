"""What every group of the script API shares: the physics, the world, the clock, and index
checks that name the function and the range."""

from __future__ import annotations

from scenes import Scene, World
from sim.physics import Physics


class ScriptError(RuntimeError):
    """A script-level error (an index out of range, a bad argument): SimTwo stops the
    script with this message."""


class APIBase:
    """The state the groups of `sim.simtwo_api.SimTwoAPI` work on.

    `period` is the script period (s). Each group may define ``_setup_<group>()``, called
    once by `SimTwoAPI.__init__`.
    """

    def __init__(self, physics: Physics, period: float) -> None:
        self._physics = physics
        self._period = period

    @property
    def physics(self) -> Physics:
        return self._physics

    @property
    def world(self) -> World:
        return self._physics.world

    @property
    def scene(self) -> Scene:
        return self._physics.world.scene

    @property
    def time(self) -> float:
        """Simulated seconds."""
        return self._physics.time

    def _robot(self, fn: str, R: int) -> int:
        """R when it is a robot index, else ScriptError naming `fn`."""
        n = len(self.scene.robots)
        if not 0 <= R < n:
            raise ScriptError(f"{fn}: no robot {R} (the scene has {n})")
        return R

    def _index(self, fn: str, what: str, i: int, count: int) -> int:
        """i when 0 <= i < count, else ScriptError naming `fn` and `what`."""
        if not 0 <= i < count:
            raise ScriptError(f"{fn}: no {what} {i} (there are {count})")
        return i
