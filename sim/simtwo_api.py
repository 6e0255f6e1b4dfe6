"""SimTwo's script functions in Python, with SimTwo's names and meanings (spec §4.6).

A route written as a SimTwo ``control.pas`` ports line by line: ``GetRobotPos2D(0)`` becomes
``api.GetRobotPos2D(0)``, ``SetAxisVoltageRef(0, 1, u)`` becomes
``api.SetAxisVoltageRef(0, 1, u)``. Units are SimTwo's: metres, radians, volts, seconds,
encoder counts. The groups live in `sim.api`; the headless Pascal host calls the same
methods by name (`pascal.dispatch`). The methods keep SimTwo's CamelCase names and argument
names on purpose.
"""

from __future__ import annotations

from sim.api.axes import AxesAPI
from sim.api.base import APIBase, ScriptError
from sim.api.bodies import BodiesAPI
from sim.api.devices import DevicesAPI
from sim.api.drawing import DrawingAPI
from sim.api.planning import PlanningAPI
from sim.api.records import TState2D
from sim.api.sensors import SensorsAPI
from sim.api.sheet import SheetAPI
from sim.api.things import ThingsAPI
from sim.api.utilities import UtilitiesAPI
from sim.physics import Physics

__all__ = ["ScriptError", "SimTwoAPI", "TState2D"]

_GROUPS = (BodiesAPI, AxesAPI, SensorsAPI, ThingsAPI, SheetAPI, DrawingAPI, DevicesAPI,
           PlanningAPI, UtilitiesAPI)  # fmt: skip


class SimTwoAPI(*_GROUPS):
    """The functions a SimTwo script calls, over a `Physics`.

    `period` is the script period (s). Messages of WriteLn go to the log and to `lines`.
    """

    def __init__(self, physics: Physics, period: float) -> None:
        APIBase.__init__(self, physics, period)
        for group in _GROUPS:
            setup = group.__dict__.get(f"_setup_{group.__name__[:-3].lower()}")
            if setup is not None:
                setup(self)
