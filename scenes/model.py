"""The scene model: plain frozen dataclasses describing a SimTwo scene (no lxml, no PyBullet).

Units everywhere: metres, radians, seconds, kilograms. Frames: SimTwo's world frame (origin
at the field centre, z up) unless a field says otherwise. Quaternions are (x, y, z, w).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from scenes.errors import SceneWarning

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RGBA = tuple[float, float, float, float]
ShapeKind = Literal["cuboid", "cylinder", "sphere"]
GREY: RGBA = (128 / 255, 128 / 255, 128 / 255, 1.0)  # SimTwo's default colour_rgb
FOCAL_LENGTH = 50.0  # SimTwo's default camera focal length, GLScene units
DECIMATION = 4  # SimTwo's default: one camera frame captured per 4 renders


@dataclass(frozen=True, slots=True)
class Source:
    """Where an element was declared: file (relative to the scene folder) and 1-based line."""

    file: str
    line: int | None = None

    def __str__(self) -> str:
        return self.file if self.line is None else f"{self.file}:{self.line}"


@dataclass(frozen=True, slots=True, kw_only=True)
class Pose3D:
    """A rigid frame: position (m) and orientation quaternion (x, y, z, w)."""

    position: Vec3 = (0.0, 0.0, 0.0)
    quaternion: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class Pose2D:
    """A robot pose as SimTwo's GetRobotPos2D reports it.

    x, y: position of the robot's main body (m, world frame); theta: heading of the main
    body's local +x axis (rad, counter-clockwise; by convention in (-pi, pi], as SimTwo reports
    it, but not wrapped here: `scenes.transforms.wrap_angle` does that).
    """

    x: float
    y: float
    theta: float


@dataclass(frozen=True, slots=True, kw_only=True)
class Texture:
    """A texture with SimTwo's object-linear mapping: s = scale·y + 0.5, t = 0.5 - scale·x.

    name: the file name as written in the XML; path: the file found (None when missing);
    scale: texture repeats per metre of object coordinate.
    """

    name: str
    path: Path | None
    scale: float = 1.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Surface:
    """Contact parameters (SimTwo's ``<surface>``): mu < 0 means the world default."""

    mu: float = -1.0
    mu2: float = -1.0
    softness: float = 1e-5
    bounce: float = 0.0
    bounce_tresh: float = 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Look:
    """How a shape is drawn: diffuse colour (RGBA in [0, 1]) and an optional texture."""

    color: RGBA = GREY
    texture: Texture | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Shape:
    """Geometry of a solid, shell or obstacle, centred on its own frame.

    size: full extents along the local x, y, z axes (m). Cylinders have their axis along
    local z: size = (2·radius, 2·radius, length). Spheres: (2·radius,) * 3.
    """

    kind: ShapeKind
    size: Vec3

    @property
    def radius(self) -> float:
        """Radius (m) of a cylinder or sphere; half the x extent of a cuboid."""
        return self.size[0] / 2

    @property
    def has_volume(self) -> bool:
        """Whether every extent is positive: a shape without volume is neither drawn nor
        colliding in the PyBullet world (PyBullet refuses zero radii and extents)."""
        return min(self.size) > 0


@dataclass(frozen=True, slots=True, kw_only=True)
class Canvas:
    """A drawable bitmap on a cuboid's +z face (SimTwo's ``<canvas width heigth>``), px."""

    width: int = 256
    height: int = 256


@dataclass(frozen=True, slots=True, kw_only=True)
class MeshRef:
    """An extra visual mesh (``<mesh file scale dx dy dz>``), shown in place of the shape."""

    name: str
    path: Path | None
    scale: float = 1.0
    offset: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class Solid:
    """A rigid body of a robot (``<solids>``, ``<wheels>``) or a free ``<things>`` body.

    pose: the body frame in the world at the scene's start placement; its origin is the
    centre of mass (SimTwo re-centres bodies that get massive shells, spec §2.3).
    shape_offset: centre of the body's own shape in the body frame (m); non-zero only after
    such a re-centring.
    mass: kg of the solid alone; inertia: (I11, I22, I33, I12, I13, I23) kg·m² if given.
    """

    name: str
    kind: str  # cuboid, cylinder, sphere, belt, propeller, wheel
    shape: Shape
    pose: Pose3D
    shape_offset: Vec3 = (0.0, 0.0, 0.0)
    mass: float = 1.0
    inertia: tuple[float, float, float, float, float, float] | None = None
    look: Look = field(default_factory=Look)
    surface: Surface = field(default_factory=Surface)
    flags: frozenset[str] = frozenset()
    canvas: Canvas | None = None
    mesh: MeshRef | None = None
    drag: tuple[float, float, float] = (0.0, 1e-5, 1e-3)  # coefficient, stokes, roll
    tag: str = ""  # GetSolidTag's string: ``<tag value>``, else empty
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Shell:
    """Extra geometry fixed to a body (``<shells>``), including the camera's box.

    body: name of the solid it is attached to; pose: relative to that body's frame.
    mass: kg (0 = massless, the default).
    """

    name: str
    body: str
    shape: Shape
    pose: Pose3D
    mass: float = 0.0
    look: Look = field(default_factory=Look)
    surface: Surface = field(default_factory=Surface)
    flags: frozenset[str] = frozenset()
    is_camera: bool = False
    tag: str = ""  # GetShellTag's string: ``<tag value>``, else empty
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraMount:
    """The robot camera (a ``<camera>`` shell), spec §3.

    robot: index of the robot in `Scene.robots`; body: the solid it is fixed to;
    pose: the camera frame relative to that body's frame — optical axis = local +z,
    image up = local +y. focal_length: GLScene units; the pixel focal length at 640×480
    is 7.5591·focal_length. decimation: one captured frame per `decimation` renders.
    """

    robot: int
    body: str
    name: str
    pose: Pose3D
    focal_length: float = FOCAL_LENGTH
    decimation: int = DECIMATION
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Motor:
    """DC motor of an axis (spec §2.5): ri Ω, li H, ki N·m/A, vmax V, imax A."""

    ri: float = 1.0
    li: float = 0.0
    ki: float = 0.014
    vmax: float = 24.0
    imax: float = 4.0
    active: bool = True
    simple: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Controller:
    """Axis controller: mode pidspeed / pidposition / state; period in seconds."""

    mode: str = "pidspeed"
    kp: float = 1.0
    ki: float = 0.0
    kd: float = 0.0
    kf: float = 0.0
    period: float = 10.0  # SimTwo's joint default really is 10 s; XML files give 10 ms
    active: bool = False


@dataclass(frozen=True, slots=True, kw_only=True)
class Drive:
    """Everything SimTwo attaches to one axis: motor, gear, encoder, controller, friction."""

    motor: Motor = field(default_factory=Motor)
    gear_ratio: float = 10.0
    encoder_ppr: int = 1000
    encoder_mean: float = 0.0
    encoder_stdev: float = -1.0
    controller: Controller = field(default_factory=Controller)
    friction_bv: float = 1e-5  # N·m·s/rad
    friction_fc: float = 1e-3  # N·m
    spring_k: float = 0.0  # N·m/rad
    spring_zero: float = 0.0  # rad


JointType = Literal["Hinge", "Slider", "Universal", "Fixed", "Ball"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Joint:
    """An articulation or a wheel axle between two solids (or a solid and the world).

    body1, body2: solid names, None for the static world. anchor: world point (m) and
    axis / axis2: world unit vectors, at the start placement. limits: (min, max) in rad
    (m for sliders), ±inf for an open side; None when unlimited.
    """

    name: str
    type: JointType
    body1: str | None
    body2: str | None
    anchor: Vec3
    axis: Vec3 = (0.0, 0.0, 1.0)
    axis2: Vec3 = (0.0, 0.0, 1.0)
    limits: tuple[float, float] | None = None
    limits2: tuple[float, float] | None = None
    wrap: bool = True
    drive: Drive = field(default_factory=Drive)
    drive2: Drive | None = None
    description: str = ""
    draw: tuple[float, float, RGBA] | None = None  # radius m, height m, colour
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Wheel:
    """A ``<wheels>`` wheel: its tyre solid and axle joint are in the robot's lists too."""

    solid: str
    joint: str
    omni: bool = False
    angle: float = 0.0  # azimuth about the robot centre, rad
    radius: float = 0.09
    width: float = 0.03
    center_distance: float = 0.2
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Beam:
    """A ray sensor's beam: length m, widths m, fan angle rad, number of rays."""

    length: float = 0.8
    initial_width: float = 0.01
    final_width: float = 0.015
    angle: float = math.radians(30)
    rays: int = 9


@dataclass(frozen=True, slots=True, kw_only=True)
class Sensor:
    """A sensor or tool (kept as data). body: the solid it is on (None: a world sensor).

    pose: relative to the body's frame (or the world for world sensors and
    `absolute_coords`); its rays point along local +z, ODE's ray axis, with the rotation
    SimTwo gives rays (Rx·Ry·Rz·Ry(90°), spec §2.6: all angles 0 point along the body's +x).
    """

    kind: str
    name: str
    body: str | None
    pose: Pose3D
    absolute_coords: bool = False
    beam: Beam = field(default_factory=Beam)
    tags: tuple[str, ...] = ()
    period: float = 0.01
    noise: dict[str, float] | None = None
    force: tuple[float, float, float] = (1.0, 0.0, 1.0)  # fmax, k1, k2
    color: RGBA = GREY
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Robot:
    """A ``<robot>`` of the scene, placed at its start pose.

    origin: the main body's zero position P0 in the robot file's frame (after re-centring),
    about which SimTwo rotates the robot. placement: the scene's ``<pos>`` (m) and
    placement_yaw: its ``<rot_deg z>`` (rad). The first solid is the main body.
    """

    name: str
    file: str
    kind: str = ""
    solids: tuple[Solid, ...] = ()
    shells: tuple[Shell, ...] = ()
    joints: tuple[Joint, ...] = ()
    wheels: tuple[Wheel, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    origin: Vec3 = (0.0, 0.0, 0.0)
    placement: Vec3 = (0.0, 0.0, 0.0)
    placement_yaw: float = 0.0
    source: Source | None = None

    @property
    def main_body(self) -> Solid:
        """The first solid: its pose is the robot's pose."""
        return self.solids[0]

    @property
    def axes(self) -> tuple[tuple[str, int], ...]:
        """SimTwo's axis indices: (joint name, 0 or 1 for a Universal's second axis)."""
        out: list[tuple[str, int]] = []
        for j in self.joints:
            if j.type in ("Hinge", "Slider", "Universal"):
                out.append((j.name, 0))
            if j.type == "Universal":
                out.append((j.name, 1))
        return tuple(out)

    def solid(self, name: str) -> Solid:
        """The solid called `name` (KeyError naming the choices when absent)."""
        for s in self.solids:
            if s.name == name:
                return s
        raise KeyError(
            f"robot {self.name!r} has no solid {name!r}; solids: {[s.name for s in self.solids]}"
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class Obstacle:
    """A static obstacle. name: group ID + obstacle ID, as SimTwo names it; pose: world."""

    name: str
    shape: Shape
    pose: Pose3D
    look: Look = field(default_factory=Look)
    surface: Surface = field(default_factory=Surface)
    canvas: Canvas | None = None
    group: str = ""
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class TrackShape:
    """A flat floor drawing (``<track>``), as world polygons (xy, m) at height z (m)."""

    kind: Literal["polygon", "line", "arc"]
    polygons: tuple[tuple[tuple[float, float], ...], ...]
    z: float
    color: RGBA
    tags: tuple[str, ...] = ()
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Marker:
    """An ArUco marker (DICT_5X5_1000) visible in the scene, found in its textures.

    corners: world points (m) of the marker's outer black square in ArUco order (as an
    un-mirrored view shows corners 0, 1, 2, 3); they lie on the face seen from the field.
    center: their mean; normal: outward unit normal of that face; size: edge length (m).
    mirrored: True when the face seen from the field shows the pattern mirrored (it then
    does not decode); obstacle: the obstacle whose texture holds it.
    """

    id: int
    corners: tuple[Vec3, Vec3, Vec3, Vec3]
    center: Vec3
    normal: Vec3
    size: float
    mirrored: bool
    obstacle: str
    source: Source | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Environment:
    """Rendering and timing settings from the scene folder's params.cfg and config_Params.ini.

    light_position: the omni light (m, world); floor_color: RGB in [0, 1] of the 24 m
    floor plane; script_period and physics_dt in seconds.
    """

    light_position: Vec3 = (1.2, -2.6, 7.5)
    floor_color: tuple[float, float, float] = (0.0, 0.451, 0.0)
    shadows: bool = True
    sky_dome: bool = True
    script_period: float = 0.04
    physics_dt: float = 0.001
    udp_port: int = 9808


@dataclass(frozen=True, slots=True, kw_only=True)
class Scene:
    """A SimTwo scene folder, read the way SimTwo reads it.

    folder: the scene folder; robots in SimTwo's index order (robot files that exist);
    camera: the robot camera (the last ``<camera>`` loaded wins), or None; constants: the
    global parser's constants after loading (upper-case names); warnings: what SimTwo would
    tolerate (missing files, unknown tags, failed expressions), each with file and line.
    """

    folder: Path
    robots: tuple[Robot, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    things: tuple[Solid, ...] = ()
    tracks: tuple[TrackShape, ...] = ()
    sensors: tuple[Sensor, ...] = ()
    camera: CameraMount | None = None
    markers: tuple[Marker, ...] = ()
    constants: dict[str, float] = field(default_factory=dict)
    environment: Environment = field(default_factory=Environment)
    warnings: tuple[SceneWarning, ...] = ()
    content_hash: str = ""

    def robot(self, name: str) -> Robot:
        """The robot with ID `name` (KeyError naming the choices when absent)."""
        for r in self.robots:
            if r.name == name:
                return r
        raise KeyError(f"no robot {name!r}; robots: {[r.name for r in self.robots]}")

    def marker(self, marker_id: int) -> Marker:
        """The marker with ArUco ID `marker_id`."""
        for m in self.markers:
            if m.id == marker_id:
                return m
        raise KeyError(f"no marker {marker_id}; markers: {sorted(m.id for m in self.markers)}")
