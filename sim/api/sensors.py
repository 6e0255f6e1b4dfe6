"""Sensors: robot and global sensors of spec §2.6 (``GetSensor*``, ``GetGlobalSensor*``).

The measurements come from `sim.sensors.Sensors`, which refreshes each sensor every
``period`` s of simulated time (``ODERobotsPublished.pas`` reads them as kept there).
"""

from __future__ import annotations

from sim.api.base import APIBase
from sim.api.records import Matrix
from sim.sensors import Sensors, SensorState


class SensorsAPI(APIBase):
    """Sensor `i` of robot `R` in the robot file's order; global sensors in SimTwo's global
    list, which holds every sensor: each robot's, then the scene's sensor files."""

    _sensors: Sensors

    def _setup_sensors(self) -> None:
        self._sensors = Sensors(self.physics)

    def _sensor(self, fn: str, R: int, i: int) -> SensorState:
        sensors = self._sensors.robots[self._robot(fn, R)]
        return sensors[self._index(fn, "sensor", i, len(sensors))]

    def _global(self, fn: str, i: int) -> SensorState:
        return self._sensors.all[self._index(fn, "global sensor", i, len(self._sensors.all))]

    def GetSensorIndex(self, R: int, ID: str) -> int:
        """Index of robot R's sensor called `ID` (case-sensitive, as SimTwo compares), −1 if
        none."""
        for i, s in enumerate(self._sensors.robots[self._robot("GetSensorIndex", R)]):
            if s.model.name == ID:
                return i
        return -1

    def GetSensorVal(self, R: int, i: int) -> float:
        """Measure 0 of the sensor, −1 while it is flagged "no measure" (an IRSharp seeing
        nothing within its beam, a sensor that measures nothing: IR, imu, beacon, ranger2d).
        Metres for IRSharp; 0/1 for capacitive, inductive, solenoid, pentip; the tag's
        number for RFID; the fraction of rays on a tagged line for floorline."""
        s = self._sensor("GetSensorVal", R, i)
        return float(s.values[0]) if s.has_measure and len(s.values) else -1.0

    def GetSensorValues(self, R: int, i: int) -> Matrix:
        """Every measure of the sensor as an n × 1 Matrix (a ranger2d's distances, m, −1
        for a ray that hit nothing), whatever their flag."""
        return self._sensor("GetSensorValues", R, i).values.reshape(-1, 1).astype(float)

    def SetSensorVin(self, R: int, i: int, Vin: int) -> None:
        """Drive a solenoid with `Vin` (0–255): while Vin > 0 it pulls what it senses."""
        self._sensor("SetSensorVin", R, i).vin = float(Vin)

    def SetSensorColor(self, R: int, i: int, Red: int, Green: int, Blue: int) -> None:
        """The sensor beam's colour, each channel 0–255 (recorded; its alpha is kept)."""
        s = self._sensor("SetSensorColor", R, i)
        s.color = (Red / 255, Green / 255, Blue / 255, s.color[3])

    def GetGlobalSensorIndex(self, ID: str) -> int:
        """Index in the global list of the first sensor called `ID` (case-sensitive), −1 if
        none; robots' sensors are in that list too."""
        for i, s in enumerate(self._sensors.all):
            if s.model.name == ID:
                return i
        return -1

    def GetGlobalSensorVal(self, i: int) -> float:
        """Measure 0 of global sensor i, flag or not (SimTwo does not look at it here: an
        IRSharp seeing nothing reads 0)."""
        s = self._global("GetGlobalSensorVal", i)
        return float(s.values[0]) if len(s.values) else -1.0

    def GetGlobalSensorValues(self, i: int) -> Matrix:
        """Every measure of global sensor i as an n × 1 Matrix."""
        return self._global("GetGlobalSensorValues", i).values.reshape(-1, 1).astype(float)

    def SetGlobalSensorVin(self, i: int, Vin: int) -> None:
        """Drive global sensor i (a solenoid) with `Vin` (0–255)."""
        self._global("SetGlobalSensorVin", i).vin = float(Vin)
