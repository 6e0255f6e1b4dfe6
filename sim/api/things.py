"""Things and obstacles (``GetThing*``, ``AddThing*``, ``GetObstacle*``...), world frame.

Thing `T` is the T-th of the scene's things (``<things>`` order), then those a script added
(AddThingBox, AddThingSphere, AddThingCylinder); obstacle `I` the I-th of the scene's
obstacles, then those added (AddOBstacleBox). Deleting one moves those after it down one
index, as SimTwo's lists do. IDs are matched case-sensitively. A thing's position and
velocity are its centre of mass's; a rotation matrix is body to world. Metres, kilograms,
newtons, seconds; colours 0–255, rgb24 a Windows TColor ($BBGGRR).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from scenes._pybullet import pb
from scenes.build import MESH_SUFFIXES
from scenes.model import Look, Obstacle, Pose3D, Shape, Solid, Surface
from scenes.transforms import pose_from, rotation
from scenes.xmlvalues import rgb24_rgba
from sim.api.base import APIBase, ScriptError
from sim.api.bodies import color_255, column, point, rgba_of, rotation_of, shape_size, sized
from sim.api.records import Matrix, TPoint3D, TRGBAColor
from sim.api.solids import base_pose, set_base_pose
from sim.physics import STATIC_MU

log = logging.getLogger(__name__)


@dataclass
class _Thing:
    """A thing as a script sees it: its model (shape, mass, look; pose as built) and colour."""

    solid: Solid
    color: TRGBAColor


@dataclass
class _Obstacle:
    """An obstacle as a script sees it: its model (pose kept for one without a body)."""

    obstacle: Obstacle
    color: TRGBAColor


class ThingsAPI(APIBase):
    """Things (free bodies) by index in the scene's order; obstacles by index too."""

    def _setup_things(self) -> None:
        self._things = [_Thing(t, color_255(t.look.color)) for t in self.scene.things]
        self._obstacles = [_Obstacle(o, color_255(o.look.color)) for o in self.scene.obstacles]

    # --- things: index, adding and deleting ------------------------------------------------

    def _thing(self, fn: str, T: int) -> int:
        """The PyBullet body of thing T, else ScriptError naming `fn`."""
        self._index(fn, "thing", T, len(self._things))
        return self.world.thing_body(T)

    def GetThingIndex(self, ID: str) -> int:
        """Index of the first thing called `ID` (case-sensitive), −1 if none."""
        for T, thing in enumerate(self._things):
            if thing.solid.name == ID:
                return T
        return -1

    def GetThingsCount(self) -> int:
        """How many things there are."""
        return len(self._things)

    def _add_thing(
        self, fn: str, ID: str, mass: float, pos: tuple, shape: Shape, rgb24: int
    ) -> int:
        if self.GetThingIndex(ID) >= 0:
            raise ScriptError(f"{fn}: duplicate thing ID {ID!r}")  # SimTwo's AddThing raises
        if not mass > 0:
            raise ScriptError(f"{fn}: mass must be positive, got {mass}")
        kind = shape.kind
        solid = Solid(name=str(ID), kind=kind, shape=shape, mass=float(mass),
                      pose=Pose3D(position=tuple(float(v) for v in pos)),
                      look=Look(color=rgb24_rgba(rgb24)))  # fmt: skip
        T = self.world.add_thing(solid)
        self._things.append(_Thing(solid, color_255(solid.look.color)))
        self.physics.set_friction(self.world.thing_body(T), -1, solid.surface.mu)
        return T

    def AddThingBox(self, ID: str, mass: float, posx: float, posY: float, posZ: float,
                    sizeX: float, sizeY: float, sizeZ: float, rgb24: int) -> int:  # fmt: skip
        """A free box of edges (sizeX, sizeY, sizeZ) m and `mass` kg, centred at (posx, posY,
        posZ), unrotated, coloured `rgb24`: its index. ScriptError on a duplicate ID."""
        shape = sized("cuboid", sizeX, sizeY, sizeZ)
        return self._add_thing("AddThingBox", ID, mass, (posx, posY, posZ), shape, rgb24)

    def AddThingSphere(self, ID: str, mass: float, posX: float, posY: float, posZ: float,
                       radius: float, rgb24: int) -> int:  # fmt: skip
        """A free sphere of `radius` m: its index (as AddThingBox)."""
        shape = sized("sphere", radius, radius, radius)
        return self._add_thing("AddThingSphere", ID, mass, (posX, posY, posZ), shape, rgb24)

    def AddThingCylinder(self, ID: str, mass: float, posx: float, posY: float, posZ: float,
                         radius: float, len: float, rgb24: int) -> int:  # fmt: skip
        """A free cylinder of `radius` and length `len` m along world z: its index."""
        shape = sized("cylinder", radius, radius, len)
        return self._add_thing("AddThingCylinder", ID, mass, (posx, posY, posZ), shape, rgb24)

    def DeleteThing(self, ID: str) -> int:
        """Remove the first thing called `ID`: the index it had, −1 if none."""
        T = self.GetThingIndex(ID)
        if T >= 0:
            self.world.delete_thing(T)
            del self._things[T]
        return T

    def ClearThings(self) -> None:
        """Remove every thing."""
        while self._things:
            self.world.delete_thing(len(self._things) - 1)
            self._things.pop()

    def MeshThing(self, ID: str, MeshFile: str, MeshShadowFile: str, MeshScale: float,
                  MeshCastsShadows: bool) -> None:  # fmt: skip
        """Draw thing `ID` as mesh `MeshFile` (relative to the scene folder) scaled by
        `MeshScale`, in place of its shape; its collision shape stays. Nothing for an
        unknown ID. PyBullet draws OBJ and STL files: another format keeps the shape (with
        a warning). The shadow mesh and shadow flag have no headless meaning."""
        T = self.GetThingIndex(ID)
        if T < 0:
            return
        path = Path(MeshFile)
        path = path if path.is_absolute() else self.scene.folder / path
        if not path.is_file():
            raise ScriptError(f"MeshThing: mesh file {MeshFile!r} not found")
        if path.suffix.lower() not in MESH_SUFFIXES:
            log.warning("MeshThing: PyBullet cannot draw %s; thing %s keeps its shape", path, ID)
            return
        self.world.rebuild_thing(T, self._thing_look(T), mesh=path, scale=float(MeshScale))

    def _thing_look(self, T: int) -> Solid:
        """Thing T's model with its colour now (a rebuilt body keeps it)."""
        thing = self._things[T]
        c = thing.color
        rgba = (c.red / 255, c.green / 255, c.blue / 255, c.alpha / 255)
        return replace(thing.solid, look=replace(thing.solid.look, color=rgba))

    # --- things: state -------------------------------------------------------------------

    def GetThingPos(self, T: int) -> TPoint3D:
        """The thing's position (its centre of mass), m."""
        return point(base_pose(self.physics.client, self._thing("GetThingPos", T)).position)

    def SetThingPos(self, T: int, x: float, y: float, z: float) -> None:
        """Move the thing to (x, y, z) m and stop its travel (SimTwo zeroes the linear
        velocity; the rotation and the spin stay)."""
        body, c = self._thing("SetThingPos", T), self.physics.client
        now = base_pose(c, body)
        pb.resetBaseVelocity(body, linearVelocity=(0.0, 0.0, 0.0), physicsClientId=c)
        set_base_pose(c, body, Pose3D(position=(x, y, z), quaternion=now.quaternion))

    def GetThingRotMat(self, T: int) -> Matrix:
        """The thing's 3×3 rotation, body to world."""
        return rotation(base_pose(self.physics.client, self._thing("GetThingRotMat", T))).copy()

    def SetThingRotationMat(self, T: int, Rot: Matrix) -> None:
        """Turn the thing to rotation `Rot` (3×3, body to world) about its position."""
        body, c = self._thing("SetThingRotationMat", T), self.physics.client
        turn = rotation_of("SetThingRotationMat", Rot)
        set_base_pose(c, body, pose_from(turn, base_pose(c, body).position))

    def _thing_velocity(self, fn: str, T: int) -> tuple[np.ndarray, np.ndarray]:
        lin, ang = pb.getBaseVelocity(self._thing(fn, T), physicsClientId=self.physics.client)
        return np.asarray(lin, float), np.asarray(ang, float)

    def GetThingSpeed(self, T: int) -> TPoint3D:
        """The thing's velocity, m/s."""
        return point(self._thing_velocity("GetThingSpeed", T)[0])

    def GetThingAngularVel(self, T: int) -> TPoint3D:
        """The thing's angular velocity, rad/s."""
        return point(self._thing_velocity("GetThingAngularVel", T)[1])

    def GetThingAgularVelMat(self, T: int) -> Matrix:
        """The thing's angular velocity, rad/s, as a 3×1 Matrix (SimTwo's spelling)."""
        return column(self._thing_velocity("GetThingAgularVelMat", T)[1])

    def SetThingSpeed(self, T: int, vx: float, vy: float, vz: float) -> None:
        """The thing's velocity, m/s (its spin stays)."""
        self._set_velocity("SetThingSpeed", T, linear=(vx, vy, vz))

    def SetThingLinearVel(self, T: int, x: float, y: float, z: float) -> None:
        """The thing's velocity, m/s (its spin stays)."""
        self._set_velocity("SetThingLinearVel", T, linear=(x, y, z))

    def SetThingAngularVel(self, T: int, x: float, y: float, z: float) -> None:
        """The thing's angular velocity, rad/s (its travel stays)."""
        self._set_velocity("SetThingAngularVel", T, angular=(x, y, z))

    def _set_velocity(
        self, fn: str, T: int, linear: tuple | None = None, angular: tuple | None = None
    ) -> None:
        lin, ang = self._thing_velocity(fn, T)
        pb.resetBaseVelocity(self.world.thing_body(T), lin if linear is None else linear,
                             ang if angular is None else angular,
                             physicsClientId=self.physics.client)  # fmt: skip

    def _push_thing(self, fn: str, T: int, force: tuple, at: tuple, relative: bool) -> None:
        """Hold a force for the next physics step (ODE's dBodyAdd*Force: they add up)."""
        body = self._thing(fn, T)
        f, lever = np.asarray(force, float), np.asarray(at, float)
        if relative:  # given in the thing's frame: turn both into the world frame now
            r = rotation(base_pose(self.physics.client, body))
            f, lever = r @ f, r @ lever
        self.physics.forces.add(body, -1, f, lever)

    def SetThingForce(self, T: int, Fx: float, Fy: float, Fz: float) -> None:
        """A force (N, world) at the thing's centre of mass for the next physics step."""
        self._push_thing("SetThingForce", T, (Fx, Fy, Fz), (0, 0, 0), relative=False)

    def SetThingRelForce(self, T: int, Fx: float, Fy: float, Fz: float) -> None:
        """A force (N, in the thing's frame) at its centre of mass for the next step."""
        self._push_thing("SetThingRelForce", T, (Fx, Fy, Fz), (0, 0, 0), relative=True)

    def SetThingForceAtRelPos(self, T: int, Fx: float, Fy: float, Fz: float, Px: float,
                              Py: float, Pz: float) -> None:  # fmt: skip
        """A force at (Px, Py, Pz) m in the thing's frame for the next step. SimTwo's own
        calls dBodyAddRelForceAtRelPos, so the force too is in the thing's frame (N)."""
        self._push_thing("SetThingForceAtRelPos", T, (Fx, Fy, Fz), (Px, Py, Pz), relative=True)

    def SetThingRelForceAtRelPos(self, T: int, Fx: float, Fy: float, Fz: float, Px: float,
                                 Py: float, Pz: float) -> None:  # fmt: skip
        """A force (N) at (Px, Py, Pz) m, both in the thing's frame, for the next step."""
        self._push_thing("SetThingRelForceAtRelPos", T, (Fx, Fy, Fz), (Px, Py, Pz), relative=True)

    def SetThingSurfaceMu(self, T: int, mu: float, mu2: float) -> None:
        """The thing's contact friction `mu` (mu < 0: the default 0.95); ODE's second
        direction `mu2` is not modelled by PyBullet."""
        self.physics.set_friction(self._thing("SetThingSurfaceMu", T), -1, float(mu))

    def GetThingColor(self, T: int, c: int) -> TRGBAColor:
        """The thing's colour, 0–255 (`c` is unused, as in SimTwo)."""
        self._thing("GetThingColor", T)
        return self._things[T].color

    def SetThingColor(self, T: int, c: int, Red: int, Green: int, Blue: int) -> None:
        """Draw the thing in (Red, Green, Blue) 0–255, opaque (`c` is unused)."""
        self._thing("SetThingColor", T)
        rgba = rgba_of(Red, Green, Blue)
        self._things[T].color = color_255(rgba)
        self.world.set_color(("thing", T), rgba)

    def GetThingSize(self, T: int) -> TPoint3D:
        """``TSolid.GetSize`` (m): a box's edges, a cylinder's (radius, radius, length), a
        sphere's radius thrice."""
        self._thing("GetThingSize", T)
        return shape_size(self._things[T].solid.shape)

    def SetThingSize(self, T: int, x: float, y: float, z: float) -> None:
        """A new shape size: box edges (x, y, z); cylinder radius x, length z; sphere radius
        x (m). PyBullet cannot resize a shape, so the body is rebuilt where it is, moving as
        it moved, with the same mass; PyBullet takes the inertia from the new shape (ODE
        keeps the old)."""
        self._thing("SetThingSize", T)
        solid = self._things[T].solid
        self._things[T].solid = replace(solid, shape=sized(solid.shape.kind, x, y, z))
        self.world.rebuild_thing(T, self._thing_look(T))

    # --- obstacles ---------------------------------------------------------------------

    def _obstacle(self, fn: str, I: int) -> int | None:  # noqa: E741
        """Obstacle I's PyBullet body (None: without volume, no body), else ScriptError."""
        self._index(fn, "obstacle", I, len(self._obstacles))
        return self.world.obstacle_body_at(I)

    def GetObstacleIndex(self, ID: str) -> int:
        """Index of the first obstacle called `ID` (case-sensitive), −1 if none."""
        for i, ob in enumerate(self._obstacles):
            if ob.obstacle.name == ID:
                return i
        return -1

    def GetObstacleColor(self, I: int) -> TRGBAColor:  # noqa: E741
        """The obstacle's colour, 0–255."""
        self._obstacle("GetObstacleColor", I)
        return self._obstacles[I].color

    def SetObstacleColor(self, I: int, Red: int, Green: int, Blue: int) -> None:  # noqa: E741
        """Draw the obstacle in (Red, Green, Blue) 0–255, opaque, from now on."""
        self._obstacle("SetObstacleColor", I)
        rgba = rgba_of(Red, Green, Blue)
        self._obstacles[I].color = color_255(rgba)
        self.world.set_color(("obstacle", I), rgba)

    def _obstacle_pose(self, fn: str, T: int) -> Pose3D:
        body = self._obstacle(fn, T)
        if body is None:
            return self._obstacles[T].obstacle.pose
        return base_pose(self.physics.client, body)

    def _place_obstacle(self, T: int, pose: Pose3D) -> None:
        body = self.world.obstacle_body_at(T)
        if body is not None:
            pb.resetBasePositionAndOrientation(body, pose.position, pose.quaternion,
                                               physicsClientId=self.physics.client)  # fmt: skip
        entry = self._obstacles[T]
        entry.obstacle = replace(entry.obstacle, pose=pose)

    def GetObstaclePos(self, T: int) -> TPoint3D:
        """The obstacle's centre, m."""
        return point(self._obstacle_pose("GetObstaclePos", T).position)

    def SetObstaclePos(self, T: int, x: float, y: float, z: float) -> None:
        """Move the obstacle's centre to (x, y, z) m, keeping its rotation."""
        now = self._obstacle_pose("SetObstaclePos", T)
        self._place_obstacle(T, Pose3D(position=(x, y, z), quaternion=now.quaternion))

    def GetObstacleRotMat(self, T: int) -> Matrix:
        """The obstacle's 3×3 rotation, body to world."""
        return rotation(self._obstacle_pose("GetObstacleRotMat", T)).copy()

    def SetObstacleRotationMat(self, T: int, Rot: Matrix) -> None:
        """Turn the obstacle to rotation `Rot` (3×3, body to world) about its centre."""
        now = self._obstacle_pose("SetObstacleRotationMat", T)
        turn = rotation_of("SetObstacleRotationMat", Rot)
        self._place_obstacle(T, pose_from(turn, now.position))

    def AddOBstacleBox(self, ID: str, posx: float, posY: float, posZ: float, sizeX: float,
                       sizeY: float, sizeZ: float, rgb24: int) -> int:  # fmt: skip
        """A static box of edges (sizeX, sizeY, sizeZ) m centred at (posx, posY, posZ),
        unrotated, coloured `rgb24`: its index (SimTwo's spelling)."""
        ob = Obstacle(name=str(ID), shape=sized("cuboid", sizeX, sizeY, sizeZ),
                      pose=Pose3D(position=(posx, posY, posZ)),
                      look=Look(color=rgb24_rgba(rgb24)), surface=Surface())  # fmt: skip
        if not ob.shape.has_volume:
            raise ScriptError(f"AddOBstacleBox: size ({sizeX}, {sizeY}, {sizeZ}) has no volume")
        index = self.world.add_obstacle(ob)
        self._obstacles.append(_Obstacle(ob, color_255(ob.look.color)))
        self.physics.set_friction(self.world.obstacle_body_at(index), -1, STATIC_MU)
        return index

    def DeleteObstacle(self, ID: str) -> int:
        """Remove the first obstacle called `ID`: the index it had, −1 if none."""
        index = self.GetObstacleIndex(ID)
        if index >= 0:
            self.world.delete_obstacle(index)
            del self._obstacles[index]
        return index

    def ClearObstacles(self) -> None:
        """Remove every obstacle."""
        while self._obstacles:
            self.world.delete_obstacle(len(self._obstacles) - 1)
            self._obstacles.pop()
