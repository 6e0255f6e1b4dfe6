"""Robots, solids and shells (SimTwo's ``GetRobot*``, ``GetSolid*``, ``GetShell*`` groups),
on the PyBullet bodies of the world. Metres, radians, kilograms, newtons, world frame.

Solid `i` of robot `R` is the robot's i-th solid (``<solids>`` order, ``<wheels>`` tyres
after them) and shell `i` its i-th shell (``<shells>`` order), as SimTwo numbers them. IDs
are matched case-sensitively, as SimTwo's ``IndexFromID`` does. A rotation matrix is the
body's, body to world (ODE's ``dBodyGetRotation``, row by row); positions and velocities
are the body's centre of mass, which is the solid's origin. Moving a solid that hangs on a
joint moves it as the joint allows (`sim.api.solids`).
"""

from __future__ import annotations

import logging

import numpy as np

from scenes._pybullet import pb
from scenes.model import RGBA, Shape
from scenes.transforms import compose, heading, inverse, rotation, transform_point
from sim.api.base import APIBase, ScriptError
from sim.api.records import Matrix, TPoint3D, TRGBAColor, TState2D
from sim.api.solids import set_solid_pose, set_solid_velocity
from sim.physics import com_position, com_velocity

log = logging.getLogger(__name__)


def color_255(rgba: RGBA) -> TRGBAColor:
    """A [0, 1] colour as SimTwo reports it: each channel round(255·c)."""
    r, g, b, a = (round(255 * c) for c in rgba)
    return TRGBAColor(r, g, b, a)


def rgba_of(Red: int, Green: int, Blue: int) -> RGBA:
    """SimTwo's ``SetColor(Red/255, Green/255, Blue/255)``: opaque (alpha 1)."""
    return (int(Red) / 255, int(Green) / 255, int(Blue) / 255, 1.0)


def shape_size(shape: Shape) -> TPoint3D:
    """``TSolid.GetSize``: a box's edges; a cylinder's (radius, radius, length); a sphere's
    radius thrice (m)."""
    if shape.kind == "cuboid":
        return point(shape.size)
    r = shape.radius
    return TPoint3D(r, r, shape.size[2] if shape.kind == "cylinder" else r)


def sized(kind: str, x: float, y: float, z: float) -> Shape:
    """A shape of `kind` of the size ``TSolid.SetSize(x, y, z)`` gives it (m): a box's edges
    (x, y, z); a cylinder of radius x and length z; a sphere of radius x."""
    size = {"cuboid": (x, y, z), "cylinder": (2 * x, 2 * x, z), "sphere": (2 * x,) * 3}
    return Shape(kind=kind, size=size[kind])


def rotation_of(fn: str, Rot: Matrix) -> np.ndarray:
    """The 3×3 rotation a script hands over (rows as SimTwo's), orthonormalised."""
    m = np.asarray(Rot, float)
    if m.ndim != 2 or m.shape[0] < 3 or m.shape[1] < 3:
        raise ScriptError(f"{fn}: a 3x3 rotation matrix is needed, got shape {m.shape}")
    u, _, vt = np.linalg.svd(m[:3, :3])  # ODE keeps rotations as unit quaternions too
    if np.linalg.det(u @ vt) < 0:  # a mirror is no rotation: the nearest proper one
        u[:, -1] = -u[:, -1]
    return u @ vt


def point(v: np.ndarray | tuple[float, ...]) -> TPoint3D:
    """A TPoint3D of three numbers, as Python floats."""
    x, y, z = (float(c) for c in v)
    return TPoint3D(x, y, z)


def column(v: np.ndarray | tuple[float, ...]) -> Matrix:
    """A 3×1 Matrix (SimTwo's ``Mzeros(3, 1)`` filled)."""
    return np.asarray(v, float).reshape(3, 1)


class BodiesAPI(APIBase):
    """Robot poses and velocities; solids and shells by index."""

    def _setup_bodies(self) -> None:
        self._solid_colors: dict[tuple[int, int], TRGBAColor] = {}
        self._shell_colors: dict[tuple[int, int], TRGBAColor] = {}
        self._solid_tags: dict[tuple[int, int], str] = {}
        self._shell_tags: dict[tuple[int, int], str] = {}
        self._solid_sizes: dict[tuple[int, int], TPoint3D] = {}

    # --- robots ---------------------------------------------------------------------------

    def GetRobotIndex(self, ID: str) -> int:
        """Index of the robot called `ID` (case-sensitive, as SimTwo), −1 if none."""
        for i, robot in enumerate(self.scene.robots):
            if robot.name == ID:
                return i
        return -1

    def GetRobotPos2D(self, R: int) -> TState2D:
        """Main body position (m) and heading (rad), world frame."""
        p = self.physics.robot_pose(self._robot("GetRobotPos2D", R))
        return TState2D(p.x, p.y, p.theta)

    def GetRobotX(self, R: int) -> float:
        """Main body x, m, world frame."""
        return self.physics.robot_pose(self._robot("GetRobotX", R)).x

    def GetRobotY(self, R: int) -> float:
        """Main body y, m, world frame."""
        return self.physics.robot_pose(self._robot("GetRobotY", R)).y

    def GetRobotTheta(self, R: int) -> float:
        """Main body heading, rad, world frame, counter-clockwise from +x."""
        return self.physics.robot_pose(self._robot("GetRobotTheta", R)).theta

    def GetRobotVel2D(self, R: int) -> TState2D:
        """(vx, vy) m/s and yaw rate rad/s of the main body, world frame."""
        v = self.physics.robot_velocity(self._robot("GetRobotVel2D", R))
        return TState2D(v.x, v.y, v.theta)

    def GetRobotVx(self, R: int) -> float:
        """Main body velocity x, m/s, world frame."""
        return self.physics.robot_velocity(self._robot("GetRobotVx", R)).x

    def GetRobotVy(self, R: int) -> float:
        """Main body velocity y, m/s, world frame."""
        return self.physics.robot_velocity(self._robot("GetRobotVy", R)).y

    def GetRobotW(self, R: int) -> float:
        """Main body yaw rate (angular velocity z), rad/s, world frame."""
        return self.physics.robot_velocity(self._robot("GetRobotW", R)).theta

    def GetRobotCenterOfMass(self, R: int) -> TPoint3D:
        """The mass-weighted mean of the robot's solids' positions (m, world): their
        shells' masses count with the solid they are on (``TRobot.CalcCenterOfMass``)."""
        robot = self.scene.robots[self._robot("GetRobotCenterOfMass", R)]
        total, moment = 0.0, np.zeros(3)
        for i in range(len(robot.solids)):
            mass = self.GetSolidMass(R, i)
            total += mass
            moment += mass * self._com(R, i)
        return point(moment / total if total > 0 else moment)

    def SetRobotPos(self, R: int, x: float, y: float, z: float, teta: float) -> None:
        """SimTwo's SetRobotPos, at once: solids to their placement turned by `teta` (rad)
        about the main body, whose zero position moves by (x, y, z) (m); velocities to 0;
        joint angles to 0, so the next GetAxisOdo counts the jump (`World.set_robot_pos`)."""
        self.world.set_robot_pos(self._robot("SetRobotPos", R), x, y, z, teta)

    # --- solids: index, mass, pose ----------------------------------------------------------

    def _solid(self, fn: str, R: int, i: int) -> str:
        """Name of solid `i` of robot `R`, else ScriptError naming `fn`."""
        solids = self.scene.robots[self._robot(fn, R)].solids
        return solids[self._index(fn, "solid", i, len(solids))].name

    def _link(self, fn: str, R: int, i: int) -> tuple[int, int]:
        return self.world.solid_link(R, self._solid(fn, R, i))

    def _com(self, R: int, i: int) -> np.ndarray:
        return np.asarray(self.world.solid_pose(R, self.scene.robots[R].solids[i].name).position)

    def GetSolidIndex(self, R: int, ID: str) -> int:
        """Index of robot R's solid called `ID` (case-sensitive), −1 if none."""
        for i, solid in enumerate(self.scene.robots[self._robot("GetSolidIndex", R)].solids):
            if solid.name == ID:
                return i
        return -1

    def GetSolidMass(self, R: int, i: int) -> float:
        """The body's mass, kg: the solid's with its massive shells'."""
        body, link = self._link("GetSolidMass", R, i)
        return float(self._dynamics(body, link)[0])

    def SetSolidMass(self, R: int, i: int, nmass: float) -> None:
        """A new mass (kg) for the body; its inertia tensor stays, as ODE's dBodySetMass
        with the old tensor keeps it (PyBullet would scale it)."""
        body, link = self._link("SetSolidMass", R, i)
        if not nmass > 0:
            raise ScriptError(f"SetSolidMass: mass must be positive, got {nmass}")
        inertia = self._dynamics(body, link)[2]
        c = self.physics.client
        pb.changeDynamics(body, link, mass=float(nmass), physicsClientId=c)
        pb.changeDynamics(body, link, localInertiaDiagonal=inertia, physicsClientId=c)

    def _dynamics(self, body: int, link: int) -> tuple:
        return pb.getDynamicsInfo(body, link, physicsClientId=self.physics.client)

    def GetSolidCenterOfMass(self, R: int, i: int) -> TPoint3D:
        """The centre of mass in the body's own frame (ODE's ``mass.c``), m: (0, 0, 0) for
        every body SimTwo builds, which it centres on its centre of mass."""
        name = self._solid("GetSolidCenterOfMass", R, i)
        body, link = self.world.solid_link(R, name)
        com = com_position(self.physics.client, body, link)
        return point(transform_point(inverse(self.world.solid_pose(R, name)), com))

    def GetSolidPos(self, R: int, i: int) -> TPoint3D:
        """The body's position (its centre of mass), m, world."""
        return point(self.world.solid_pose(R, self._solid("GetSolidPos", R, i)).position)

    def GetSolidPosMat(self, R: int, i: int) -> Matrix:
        """GetSolidPos as a 3×1 Matrix."""
        return column(self.world.solid_pose(R, self._solid("GetSolidPosMat", R, i)).position)

    def GetSolidX(self, R: int, i: int) -> float:
        """Solid x, m, world."""
        return self.world.solid_pose(R, self._solid("GetSolidX", R, i)).position[0]

    def GetSolidY(self, R: int, i: int) -> float:
        """Solid y, m, world."""
        return self.world.solid_pose(R, self._solid("GetSolidY", R, i)).position[1]

    def GetSolidZ(self, R: int, i: int) -> float:
        """Solid z, m, world."""
        return self.world.solid_pose(R, self._solid("GetSolidZ", R, i)).position[2]

    def GetSolidTheta(self, R: int, i: int) -> float:
        """Heading of the body's local +x axis, rad, CCW from world +x, in (−π, π]."""
        return heading(self.world.solid_pose(R, self._solid("GetSolidTheta", R, i)))

    def GetSolidRotMat(self, R: int, i: int) -> Matrix:
        """The body's 3×3 rotation, body to world (its columns are the body's axes)."""
        return rotation(self.world.solid_pose(R, self._solid("GetSolidRotMat", R, i))).copy()

    def SetSolidPos(self, R: int, i: int, x: float, y: float, z: float) -> None:
        """Move the body to (x, y, z) m, world, keeping its rotation and velocities."""
        name = self._solid("SetSolidPos", R, i)
        set_solid_pose(self.world, R, name, position=np.array([x, y, z], float))

    def SetSolidPosMat(self, R: int, i: int, P: Matrix) -> None:
        """SetSolidPos from a 3×1 Matrix (its first column's rows 0–2)."""
        p = np.asarray(P, float)
        if p.ndim != 2 or p.shape[0] < 3 or p.shape[1] < 1:
            raise ScriptError(f"SetSolidPosMat: a 3x1 matrix is needed, got shape {p.shape}")
        self.SetSolidPos(R, i, p[0, 0], p[1, 0], p[2, 0])

    def SetSolidRotationMat(self, R: int, i: int, Rot: Matrix) -> None:
        """Turn the body to rotation `Rot` (3×3, body to world) about its own position."""
        name = self._solid("SetSolidRotationMat", R, i)
        set_solid_pose(self.world, R, name, turn=rotation_of("SetSolidRotationMat", Rot))

    # --- solids: velocities and forces ------------------------------------------------------

    def _solid_velocity(self, fn: str, R: int, i: int) -> tuple[np.ndarray, np.ndarray]:
        body, link = self._link(fn, R, i)
        return com_velocity(self.physics.client, body, link)

    def GetSolidLinearVel(self, R: int, i: int) -> TPoint3D:
        """Velocity of the body's centre of mass, m/s, world."""
        return point(self._solid_velocity("GetSolidLinearVel", R, i)[0])

    def GetSolidLinearVelMat(self, R: int, i: int) -> Matrix:
        """GetSolidLinearVel as a 3×1 Matrix."""
        return column(self._solid_velocity("GetSolidLinearVelMat", R, i)[0])

    def GetSolidAgularVelMat(self, R: int, i: int) -> Matrix:
        """The body's angular velocity, rad/s, world, as a 3×1 Matrix (SimTwo's spelling)."""
        return column(self._solid_velocity("GetSolidAgularVelMat", R, i)[1])

    def GetSolidVx(self, R: int, i: int) -> float:
        """Solid velocity x, m/s, world."""
        return float(self._solid_velocity("GetSolidVx", R, i)[0][0])

    def GetSolidVy(self, R: int, i: int) -> float:
        """Solid velocity y, m/s, world."""
        return float(self._solid_velocity("GetSolidVy", R, i)[0][1])

    def GetSolidVz(self, R: int, i: int) -> float:
        """Solid velocity z, m/s, world."""
        return float(self._solid_velocity("GetSolidVz", R, i)[0][2])

    def SetSolidLinearVel(self, R: int, i: int, x: float, y: float, z: float) -> None:
        """Velocity of the body's centre of mass, m/s, world."""
        name = self._solid("SetSolidLinearVel", R, i)
        set_solid_velocity(self.world, R, name, linear=np.array([x, y, z], float))

    def SetSolidAngularVel(self, R: int, i: int, x: float, y: float, z: float) -> None:
        """The body's angular velocity, rad/s, world."""
        name = self._solid("SetSolidAngularVel", R, i)
        set_solid_velocity(self.world, R, name, angular=np.array([x, y, z], float))

    def SetSolidForce(self, R: int, i: int, Fx: float, Fy: float, Fz: float) -> None:
        """A force (N, world) at the body's centre of mass during the next physics step
        only: SimTwo's ``dBodySetForce``, so a second call before that step replaces it."""
        body, link = self._link("SetSolidForce", R, i)
        self.physics.forces.set(body, link, np.array([Fx, Fy, Fz], float))

    def SetSolidSurfaceFriction(self, R: int, i: int, mu: float, mu2: float) -> None:
        """Contact friction `mu` of the body (mu < 0: the default 0.95). PyBullet has one
        friction per link: this sets it for the solid and its shells alike, and `mu2` (ODE's
        second friction direction, for omni wheels and belts) is not modelled."""
        self.physics.set_friction(*self._link("SetSolidSurfaceFriction", R, i), float(mu))

    # --- solids: looks, tags, size ----------------------------------------------------------

    def GetSolidColor(self, R: int, i: int) -> TRGBAColor:
        """The body's colour, each channel 0–255."""
        self._solid("GetSolidColor", R, i)
        default = color_255(self.scene.robots[R].solids[i].look.color)
        return self._solid_colors.get((R, i), default)

    def SetSolidColor(self, R: int, I: int, Red: int, Green: int, Blue: int) -> None:  # noqa: E741
        """Draw the body's own shape in (Red, Green, Blue) 0–255, opaque, from now on."""
        name = self._solid("SetSolidColor", R, I)
        rgba = rgba_of(Red, Green, Blue)
        self._solid_colors[(R, I)] = color_255(rgba)
        self.world.set_color(("solid", R, name), rgba)

    def GetSolidTag(self, R: int, i: int) -> str:
        """The solid's tag string (its ``<tag value>``, else empty) as last set."""
        self._solid("GetSolidTag", R, i)
        return self._solid_tags.get((R, i), self.scene.robots[R].solids[i].tag)

    def SetSolidTag(self, R: int, i: int, newTag: str) -> None:
        """A new tag string for the solid."""
        self._solid("SetSolidTag", R, i)
        self._solid_tags[(R, i)] = str(newTag)

    def GetSolidSize(self, R: int, i: int) -> TPoint3D:
        """``TSolid.GetSize`` (m): a box's edges, a cylinder's (radius, radius, length), a
        sphere's radius thrice; as last set by SetSolidSize."""
        self._solid("GetSolidSize", R, i)
        default = shape_size(self.scene.robots[R].solids[i].shape)
        return self._solid_sizes.get((R, i), default)

    def SetSolidSize(self, R: int, i: int, x: float, y: float, z: float) -> None:
        """Record a new size (box edges x, y, z; cylinder radius x and length z; sphere
        radius x) that GetSolidSize reports. PyBullet cannot resize the shapes of a body it
        has built, and rebuilding a robot's multibody would lose its joint states, so the
        robot's geometry stays as built (a warning says so); things do resize
        (SetThingSize)."""
        name = self._solid("SetSolidSize", R, i)
        kind = self.scene.robots[R].solids[i].shape.kind
        self._solid_sizes[(R, i)] = shape_size(sized(kind, x, y, z))
        log.warning("SetSolidSize(%d, %d): robot %s's solid %s keeps its built geometry in "
                    "PyBullet", R, i, self.scene.robots[R].name, name)  # fmt: skip

    # --- shells -------------------------------------------------------------------------

    def _shell(self, fn: str, R: int, i: int) -> int:
        shells = self.scene.robots[self._robot(fn, R)].shells
        return self._index(fn, "shell", i, len(shells))

    def GetShellPos(self, R: int, i: int) -> TPoint3D:
        """World position (m) of the shell's own frame, on the body it is fixed to."""
        shell = self.scene.robots[R].shells[self._shell("GetShellPos", R, i)]
        pose = compose(self.world.solid_pose(R, shell.body), shell.pose)
        return point(pose.position)

    def GetShellColor(self, R: int, i: int) -> TRGBAColor:
        """The shell's colour, each channel 0–255."""
        shell = self.scene.robots[R].shells[self._shell("GetShellColor", R, i)]
        return self._shell_colors.get((R, i), color_255(shell.look.color))

    def SetShellColor(self, R: int, i: int, Red: int, Green: int, Blue: int) -> None:
        """Draw the shell in (Red, Green, Blue) 0–255, opaque, from now on."""
        self._shell("SetShellColor", R, i)
        rgba = rgba_of(Red, Green, Blue)
        self._shell_colors[(R, i)] = color_255(rgba)
        self.world.set_color(("shell", R, i), rgba)

    def GetShellTag(self, R: int, i: int) -> str:
        """The shell's tag string (its ``<tag value>``, else empty) as last set."""
        shell = self.scene.robots[R].shells[self._shell("GetShellTag", R, i)]
        return self._shell_tags.get((R, i), shell.tag)

    def SetShellTag(self, R: int, i: int, newTag: str) -> None:
        """A new tag string for the shell."""
        self._shell("SetShellTag", R, i)
        self._shell_tags[(R, i)] = str(newTag)
