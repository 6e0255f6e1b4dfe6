"""Where the robot may stand: the field and the obstacles, seen from above.

The rule (also written into every dataset.json): a spot is free when the robot's footprint —
its solids and shells projected on the floor — stays on the field and clear of every obstacle
and every other robot (the parts) at any heading. Turning the footprint through all headings
about the main body sweeps a disc of radius R (the footprint's farthest point), so the test
is: that disc lies inside the field and meets no obstacle. The field is the largest flat
obstacle the robot stands on; obstacles lower than the robot can step over
(`STEP_HEIGHT`) or entirely above it do not block.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenes.model import Obstacle, Pose3D, Robot, Scene, Shape
from scenes.transforms import compose, rotation

STEP_HEIGHT = 0.005  # m: the robot drives over anything lower (the 1 mm field mat)
_RIM_POINTS = 32

FREE_SPACE_RULE = (
    "A spot (x, y) is free when the disc of radius R about it lies inside the field and "
    "meets no obstacle or other robot: R is the largest distance from the main body's "
    "origin to the robot's solids and shells projected on the floor, so the footprint stays "
    "clear at any heading. The field is the largest flat obstacle (at most "
    f"{STEP_HEIGHT * 1000:g} mm tall) under the robot; obstacles below {STEP_HEIGHT * 1000:g} "
    "mm or above the robot's top do not block."
)


@dataclass(frozen=True)
class FreeSpace:
    """The floor seen from above, for one robot of a scene.

    radius: R of the swept footprint (m). field: the field's outline (convex polygon, world
    xy, counter-clockwise) or None when the scene has no field. blocks: outlines of
    everything that blocks the robot, with their names.
    """

    radius: float
    field: np.ndarray | None
    blocks: tuple[tuple[str, np.ndarray], ...]

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the field, m (of the blocks when there is no field)."""
        pts = self.field if self.field is not None else np.vstack([b for _, b in self.blocks])
        return (float(pts[:, 0].min()), float(pts[:, 1].min()),
                float(pts[:, 0].max()), float(pts[:, 1].max()))  # fmt: skip

    def free(self, xy: np.ndarray) -> np.ndarray:
        """For N world points (N×2, m): whether the robot may stand there (bool array)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        ok = np.ones(len(xy), dtype=bool)
        if self.field is not None:
            inside, dist = _inside_and_distance(xy, self.field)
            ok &= inside & (dist >= self.radius)
        for _, poly in self.blocks:
            inside, dist = _inside_and_distance(xy, poly)
            ok &= ~inside & (dist >= self.radius)
        return ok


def free_space(scene: Scene, robot: int) -> FreeSpace:
    """The free space of robot `robot` (index in `scene.robots`) in `scene`."""
    me = scene.robots[robot]
    parts = list(_robot_parts(me))
    origin = np.asarray(me.main_body.pose.position)
    points = np.vstack([_outline_points(shape, pose) for shape, pose in parts])
    radius = float(np.max(np.hypot(points[:, 0] - origin[0], points[:, 1] - origin[1])))
    radius += max(shape.size[0] for shape, _ in parts) / 2 * (1 - math.cos(math.pi / _RIM_POINTS))
    z_low = min(_z_range(shape, pose)[0] for shape, pose in parts)
    z_high = max(_z_range(shape, pose)[1] for shape, pose in parts)
    field = _field(scene.obstacles, origin)
    blocks: list[tuple[str, np.ndarray]] = []
    for ob in scene.obstacles:
        lo, hi = _z_range(ob.shape, ob.pose)
        if hi <= z_low + STEP_HEIGHT or lo >= z_high:
            continue
        blocks.append((ob.name, _hull(_outline_points(ob.shape, ob.pose))))
    for i, other in enumerate(scene.robots):
        if i == robot or not other.solids:
            continue
        pts = np.vstack([_outline_points(s, p) for s, p in _robot_parts(other)])
        blocks.append((other.name, _hull(pts)))
    return FreeSpace(radius=radius, field=field, blocks=tuple(blocks))


def _robot_parts(robot: Robot):
    """(shape, world pose) of every solid and shell of a robot at its start placement."""
    by_name = {s.name: s for s in robot.solids}
    for s in robot.solids:
        yield s.shape, compose(s.pose, Pose3D(position=s.shape_offset))
    for sh in robot.shells:
        yield sh.shape, compose(by_name[sh.body].pose, sh.pose)


def _field(obstacles: tuple[Obstacle, ...], origin: np.ndarray) -> np.ndarray | None:
    """Outline of the largest flat obstacle under the robot's start position."""
    best, best_area = None, 0.0
    for ob in obstacles:
        lo, hi = _z_range(ob.shape, ob.pose)
        if hi - lo > STEP_HEIGHT or hi > STEP_HEIGHT:
            continue
        poly = _hull(_outline_points(ob.shape, ob.pose))
        inside, _ = _inside_and_distance(origin[None, :2], poly)
        area = _area(poly)
        if inside[0] and area > best_area:
            best, best_area = poly, area
    return best


def _outline_points(shape: Shape, pose: Pose3D) -> np.ndarray:
    """World points whose convex hull, seen from above, covers the shape (N×2)."""
    r = rotation(pose)
    sx, sy, sz = (v / 2 for v in shape.size)
    if shape.kind == "cuboid":
        local = np.array([[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)])
    else:
        a = np.linspace(0, 2 * math.pi, _RIM_POINTS, endpoint=False)
        rim = np.stack([sx * np.cos(a), sx * np.sin(a)], axis=1)
        if shape.kind == "cylinder":
            local = np.vstack([np.column_stack([rim, np.full(len(a), z)]) for z in (-sz, sz)])
        else:  # a sphere's shadow is a disc whatever its orientation
            return rim + np.asarray(pose.position)[:2]
    return (local @ r.T + np.asarray(pose.position))[:, :2]


def _z_range(shape: Shape, pose: Pose3D) -> tuple[float, float]:
    """Lowest and highest world z of a shape (m)."""
    r = rotation(pose)
    half = np.asarray(shape.size) / 2
    if shape.kind == "sphere":
        extent = half[0]
    elif shape.kind == "cylinder":
        axis = r[:, 2]
        extent = abs(axis[2]) * half[2] + math.sqrt(max(0.0, 1 - axis[2] ** 2)) * half[0]
    else:
        extent = float(np.abs(r[2]) @ half)
    z = pose.position[2]
    return z - extent, z + extent


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2-D points, by the monotone chain."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) <= 2:
        return np.array(pts)

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def _inside_and_distance(xy: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For points (N×2) and a convex CCW polygon: inside flags and distance to its outline."""
    a = poly
    b = np.roll(poly, -1, axis=0)
    edge = b - a  # (E, 2)
    rel = xy[:, None, :] - a[None, :, :]  # (N, E, 2)
    cross = edge[None, :, 0] * rel[:, :, 1] - edge[None, :, 1] * rel[:, :, 0]
    inside = np.all(cross >= 0, axis=1)
    length2 = np.maximum((edge**2).sum(axis=1), 1e-300)
    t = np.clip((rel * edge[None]).sum(axis=2) / length2[None], 0.0, 1.0)
    nearest = a[None] + t[:, :, None] * edge[None]
    dist = np.sqrt(((xy[:, None, :] - nearest) ** 2).sum(axis=2)).min(axis=1)
    return inside, dist
