"""SimTwo's joint waypoint files (``Viewer.pas: LoadJointWayPointsFromXML`` and
``SaveJointWayPointsToXML``), read and written as SimTwo reads and writes them.

The format::

    <joint_waypoints>
      <state ID='name' final_time='1.5'>          final_time in s
        <joint ID='J1' axis='2' theta='30' w='0'/> axis 1 (default) or 2 of the joint;
      </state>                                     theta in degrees
    </joint_waypoints>

Reading, each ``<state>`` adds one waypoint (pos = radians(theta), speed = w, t =
final_time) to every axis it names, then one to every other axis that has none at that
time, repeating the axis' last waypoint (0, 0 if it has none). Joint IDs match
case-sensitively; unknown joints and axes are skipped. SimTwo's quirk is kept on purpose:
it writes ``w`` in degrees/s but reads it back unconverted, so a saved file read back has
its speeds × 180/π. Writing, an axis whose waypoint equals its previous one (within 1e-8)
is left out of that state, ``axis`` is written only for a second axis, numbers as ``%g``.
"""

from __future__ import annotations

import logging
import math
import xml.etree.ElementTree as ET
from pathlib import Path

from scenes.model import Robot
from sim.api.records import TAxisPoint

log = logging.getLogger(__name__)

SAME_TIME = 1e-5  # s: an axis already has a waypoint at a state's time
SAME_POINT = 1e-8  # rad, rad/s: a waypoint equal to the previous one is not written


def _real(node: ET.Element, name: str, default: float) -> float:
    try:
        return float(node.get(name, default))
    except ValueError:
        return default


def _int(node: ET.Element, name: str, default: int) -> int:
    try:
        return int(node.get(name, default))
    except ValueError:
        return default


def load(path: Path, robot: Robot) -> tuple[list[list[TAxisPoint]], list[str]]:
    """The waypoints of `robot`'s axes (in `Robot.axes` order) and the states' IDs read
    from `path`; no waypoints when the file cannot be read (SimTwo only logs it)."""
    points: list[list[TAxisPoint]] = [[] for _ in robot.axes]
    ids: list[str] = []
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        log.warning("LoadJointWayPoints: %s: %s", path, e)
        return points, ids
    if root.tag != "joint_waypoints":
        return points, ids
    index = {axis: i for i, axis in enumerate(robot.axes)}
    for state in root:
        if state.tag != "state":
            continue
        t = _real(state, "final_time", 0.0)
        for joint in state:
            if joint.tag != "joint":
                continue
            axis = index.get((joint.get("ID", "-1"), _int(joint, "axis", 1) - 1))
            if axis is not None:
                pos = math.radians(_real(joint, "theta", 0.0))
                points[axis].append(TAxisPoint(pos, _real(joint, "w", 0.0), t))
        ids.append(state.get("ID", ""))
        for axis_points in points:
            if axis_points and abs(axis_points[-1].final_time - t) < SAME_TIME:
                continue
            last = axis_points[-1] if axis_points else TAxisPoint(0.0, 0.0, 0.0)
            axis_points.append(TAxisPoint(last.pos, last.speed, t))
    return points, ids


def save(path: Path, robot: Robot, points: list[list[TAxisPoint]], ids: list[str]) -> None:
    """Write `robot`'s waypoints to `path` as SimTwo does; nothing for a robot without axes.
    IndexError when an axis has fewer waypoints than there are states (SimTwo's list index
    error)."""
    if not robot.axes:
        return
    root = ET.Element("joint_waypoints")
    for k, state_id in enumerate(ids):
        t = points[0][k].final_time  # SimTwo writes the first axis' time
        state = ET.SubElement(root, "state", {"ID": state_id, "final_time": f"{t:.15g}"})
        for (name, part), axis_points in zip(robot.axes, points, strict=True):
            p = axis_points[k]
            if k > 0:
                q = axis_points[k - 1]
                if abs(q.pos - p.pos) < SAME_POINT and abs(q.speed - p.speed) < SAME_POINT:
                    continue
            attrs = {"ID": name}
            if part:
                attrs["axis"] = str(part + 1)
            attrs["theta"] = f"{math.degrees(p.pos):.15g}"
            attrs["w"] = f"{math.degrees(p.speed):.15g}"
            ET.SubElement(state, "joint", attrs)
    ET.indent(root)
    tree = ET.ElementTree(root)
    tree.write(path, encoding="utf-8", xml_declaration=True)
