"""Sensors: robot and global sensors of spec §2.6 (``GetSensor*``, ``GetGlobalSensor*``)."""

from __future__ import annotations

from sim.api.base import APIBase


class SensorsAPI(APIBase):
    """Sensor `i` of robot `R` in the robot file's order; global sensors in the scene's."""
