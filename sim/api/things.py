"""Things and obstacles (``GetThing*``, ``AddThing*``, ``GetObstacle*``), world frame."""

from __future__ import annotations

from sim.api.base import APIBase


class ThingsAPI(APIBase):
    """Things (free bodies) by index in the scene's order; obstacles by index too."""
