"""A headless PyBullet world built from a scene model, and the robot camera's renders."""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import math
import tempfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from scenes._quiet import quiet_stdout

with quiet_stdout():  # pybullet prints its build time on import, which would spoil --json
    import pybullet as pb

from scenes.camera import CameraModel, check_supersample, view_matrix
from scenes.model import Joint, Look, Pose2D, Pose3D, Robot, Scene, Shape, Solid, Texture
from scenes.placement import poses_at, start_pose
from scenes.textures import read_texture, texture_coords
from scenes.transforms import compose, pose_from, rot_z, rotation

log = logging.getLogger(__name__)

Renderer = Literal["tiny", "egl"]
# How set_robot_pose holds a robot: as its scene file places it, or as it rests on the floor.
Attitude = Literal["placed", "rest"]
ATTITUDES = ("placed", "rest")
_EGL_WINDOW = (2560, 2048)  # PyBullet's EGL plugin draws into this and stretches larger frames
_SETTLE_S = 1.0  # s of physics for a robot to come to rest (`World.rest_offset`)
_SKY_RGB = np.array([0.45, 0.6, 0.9]) * 255  # GLEarthSkyDome's sky colour (spec §3.4)
_AMBIENT = 0.21  # GLScene: global 0.3·0.2 + light 0.753·0.2 on the default material
_JOINTS = {
    "Hinge": pb.JOINT_REVOLUTE,
    "Slider": pb.JOINT_PRISMATIC,
    "Fixed": pb.JOINT_FIXED,
    "Ball": pb.JOINT_SPHERICAL,
    "Universal": pb.JOINT_SPHERICAL,  # PyBullet has no universal joint
}


@dataclass(frozen=True, slots=True)
class _Part:
    """One drawn and colliding piece of a body, in the body's PyBullet frame."""

    shape: Shape
    frame: Pose3D
    look: Look
    collides: bool = True


@dataclass(frozen=True, slots=True)
class _SolidRef:
    """Where a solid lives in PyBullet: body id, link (-1 = base) and frame offset.

    offset: the solid's frame relative to the PyBullet link frame.
    """

    body: int
    link: int
    offset: Pose3D


class World:
    """A PyBullet DIRECT client holding one scene: static obstacles, robots, things, tracks.

    Use as a context manager, or call `close()`. Renders are deterministic: the same pose
    gives the same pixels. `attitude` says how `set_robot_pose` holds a robot: "placed" as
    its scene file places it, "rest" as it rests on the floor (`rest_offset`). `supersample`
    k > 1 renders every image at k times its width and height and averages each k × k block:
    edges come out anti-aliased, as in SimTwo's multisampled viewer, at about k² the cost.
    """

    def __init__(
        self,
        scene: Scene,
        *,
        width: int = 640,
        height: int = 480,
        renderer: Renderer = "tiny",
        shadows: bool = False,
        attitude: Attitude = "placed",
        supersample: int = 1,
    ) -> None:
        if renderer not in ("tiny", "egl"):
            raise ValueError(f"unknown renderer {renderer!r}; choose 'tiny' or 'egl'")
        if attitude not in ATTITUDES:
            raise ValueError(f"unknown attitude {attitude!r}; choose one of {ATTITUDES}")
        self.attitude = attitude
        self.supersample = check_supersample(supersample)
        # The largest frame rendered: the image, or SimTwo's frame the ambiguity judge draws.
        largest = (supersample * max(width, 640), supersample * max(height, 480))
        if renderer == "egl" and (largest[0] > _EGL_WINDOW[0] or largest[1] > _EGL_WINDOW[1]):
            raise ValueError(f"renderer 'egl' with supersample {supersample}: frames up to "
                             f"{largest[0]}×{largest[1]} px exceed the EGL plugin's "
                             f"{_EGL_WINDOW[0]}×{_EGL_WINDOW[1]}")  # fmt: skip
        if scene.camera is None:
            log.info("scene %s has no robot camera; render() needs one", scene.folder)
        self.scene = scene
        self.renderer = renderer
        self.shadows = shadows
        focal = scene.camera.focal_length if scene.camera else 50.0
        self.camera = CameraModel(focal_length=focal).resized(width, height)
        self._tmp = tempfile.TemporaryDirectory(prefix="simtwo-bridge-")
        self._textures: dict[Path, int] = {}
        self._meshes = 0
        self._solids: dict[tuple[int, str], _SolidRef] = {}
        self._robot_bodies: list[list[int]] = []  # PyBullet bodies of each robot
        self._obstacle_bodies: dict[str, int] = {}
        self._com: dict[int, Pose3D] = {}
        self._static_bodies: list[int] = []
        self._joint_links: dict[tuple[int, str], tuple[int, int]] = {}  # → (body, link)
        self._rest: dict[int, Pose3D] = {}
        self.client = pb.connect(pb.DIRECT)
        self._plugin: int | None = None
        try:
            if renderer == "egl":
                self._load_egl()
            self._build()
        except pb.error as e:
            self.close()
            raise RuntimeError(f"PyBullet could not build scene {scene.folder}: {e}") from e
        except Exception:
            self.close()
            raise
        env = scene.environment
        light = np.asarray(env.light_position, dtype=float)
        self._light = (light / np.linalg.norm(light)).tolist()
        # TinyRenderer puts pixel centres half a pixel off OpenGL's (measured: +0.5 px right,
        # -0.5 px down); shifting the frustum back makes renders match the pinhole model.
        self._pixel_shift = (-0.5, 0.5) if renderer == "tiny" else (0.0, 0.0)
        # Every light argument on every call: PyBullet keeps the last ones otherwise.
        self.image_options = {
            "projectionMatrix": self.camera.projection_matrix(self._pixel_shift),
            "renderer": pb.ER_BULLET_HARDWARE_OPENGL if renderer == "egl" else pb.ER_TINY_RENDERER,
            "lightDirection": self._light,
            "lightColor": [1.0, 1.0, 1.0],
            "lightDistance": 10.0,
            "lightAmbientCoeff": _AMBIENT,
            "lightDiffuseCoeff": 1.0,
            "lightSpecularCoeff": 0.0,
            "shadow": 1 if shadows else 0,
            "physicsClientId": self.client,
        }
        self._ray_cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        # The floor plane's colour as TinyRenderer would light it (normal +z).
        lit = min(1.0, _AMBIENT + max(0.0, self._light[2]))
        self._floor_rgba = _packed(np.asarray(env.floor_color) * lit * 255)
        self._sky_rgba = _packed(_SKY_RGB if env.sky_dome else np.zeros(3))  # else plain
        try:
            if renderer == "egl":
                # The EGL plugin lights its first two frames differently: use them up.
                for _ in range(2):
                    self.render_from(Pose3D())
        except Exception:
            self.close()
            raise

    def obstacle_body(self, name: str) -> int:
        """PyBullet body id of the obstacle called `name` (as in `Scene.obstacles`)."""
        return self._obstacle_bodies[name]

    def static_bodies(self) -> tuple[int, ...]:
        """PyBullet body ids of everything static: the floor plane and every obstacle."""
        return tuple(self._static_bodies)

    def solid_link(self, robot: int, solid: str) -> tuple[int, int]:
        """(PyBullet body, link index, −1 for a base) holding robot `robot`'s solid `solid`."""
        ref = self._solids[(robot, solid)]
        return ref.body, ref.link

    def joint_link(self, robot: int, joint: str) -> tuple[int, int]:
        """(PyBullet body, link index) of robot `robot`'s joint `joint`: the link's joint is
        that joint, its angle measured as SimTwo measures it (body1 relative to body2)."""
        return self._joint_links[(robot, joint)]

    def robot_bodies(self, robot: int) -> tuple[int, ...]:
        """PyBullet body ids of robot `robot` (one multibody per group of joined solids)."""
        return tuple(self._robot_bodies[robot])

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the PyBullet client and remove temporary files (idempotent)."""
        if getattr(self, "client", -1) >= 0:
            try:
                if self._plugin is not None:
                    with quiet_stdout():
                        pb.unloadPlugin(self._plugin, physicsClientId=self.client)
                pb.disconnect(self.client)
            except pb.error:
                pass
            self.client = -1
        tmp = getattr(self, "_tmp", None)
        if tmp is not None:
            tmp.cleanup()
            self._tmp = None

    # --- placing and rendering ----------------------------------------------------------

    @property
    def camera_robot(self) -> int:
        """Index of the robot that carries the camera."""
        if self.scene.camera is None:
            raise ValueError(f"scene {self.scene.folder} has no <camera> shell")
        return self.scene.camera.robot

    def set_robot_pose(self, robot: int, pose: Pose2D) -> None:
        """Place robot `robot` with its main body at `pose` (m, rad, world frame).

        Joints keep their angles; GetRobotPos2D reports exactly `pose`. With the world's
        attitude "placed" the robot keeps the height and attitude of its scene file (SimTwo
        at t = 0); with "rest" it is tilted and raised by `rest_offset`, as SimTwo's running
        physics holds it. See `scenes.placement`.
        """
        targets = poses_at(self.scene.robots[robot], pose)
        rest = self.rest_offset(robot) if self.attitude == "rest" else Pose3D()
        if rest != Pose3D():
            main = targets[0]  # the main body is the first solid
            tilt = compose(compose(main, rest), _inverse(main))
            targets = [compose(tilt, t) for t in targets]
        self.place_solids(robot, targets)

    def rest_offset(self, robot: int) -> Pose3D:
        """How robot `robot`'s main body rests on the floor relative to its placement in the
        scene file, in the main body's frame: the roll and pitch, and the rise (m), it settles
        to under gravity with its joints held, found once by a physics settle of 1 s at its
        start pose. Yaw and sideways drift are left out. Pose3D() (none), with a warning, for
        a robot that does not come to rest within 5° and 2 cm of its placement.

        SimTwo places the AGV of the RobotAtFactory scenes with its wheels 1 mm inside the
        field and its slide pad 0.5 mm inside (spec §6.6): its physics pushes it up and it
        settles 0.5° nose-up, which its camera shows."""
        if robot not in self._rest:
            self._rest[robot] = self._settle(robot)
        return self._rest[robot]

    def _settle(self, robot: int) -> Pose3D:
        model = self.scene.robots[robot]
        main = model.main_body.name
        saved = pb.saveState(physicsClientId=self.client)
        try:
            self.place_solids(robot, poses_at(model, start_pose(model)))
            placed = self.solid_pose(robot, main)
            pb.setGravity(0, 0, -9.81, physicsClientId=self.client)
            dt = self.scene.environment.physics_dt
            pb.setPhysicsEngineParameter(fixedTimeStep=dt, physicsClientId=self.client)
            for body in self._robot_bodies[robot]:
                for j in range(pb.getNumJoints(body, physicsClientId=self.client)):
                    pb.setJointMotorControl2(body, j, pb.VELOCITY_CONTROL, targetVelocity=0,
                                             force=10.0, physicsClientId=self.client)  # fmt: skip
            for _ in range(round(_SETTLE_S / dt)):
                pb.stepSimulation(physicsClientId=self.client)
            rested = self.solid_pose(robot, main)
        finally:
            pb.setGravity(0, 0, 0, physicsClientId=self.client)
            pb.restoreState(saved, physicsClientId=self.client)
            pb.removeState(saved, physicsClientId=self.client)
        rel = compose(_inverse(placed), rested)
        r = rotation(rel)
        yaw = math.atan2(r[1, 0], r[0, 0])
        tilt = rot_z(-yaw) @ r  # roll and pitch only: the heading stays the placement's
        angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(tilt) - 1) / 2))))
        rise = float(rel.position[2])
        if angle > 5.0 or abs(rise) > 0.02:
            log.warning("robot %s does not come to rest on the floor (%.1f°, %.1f mm): "
                        "rendering it as placed", model.name, angle, rise * 1e3)  # fmt: skip
            return Pose3D()
        return pose_from(tilt, (0.0, 0.0, rise))

    def place_solids(self, robot: int, targets: list[Pose3D]) -> None:
        """Move robot `robot`'s solids to `targets` (one world pose per solid, in the robot's
        order, as `scenes.placement` computes them) and stop them."""
        model = self.scene.robots[robot]
        for solid, target in zip(model.solids, targets, strict=True):
            ref = self._solids.get((robot, solid.name))
            if ref is None or ref.link != -1:
                continue
            frame = compose(target, _inverse(ref.offset))
            com = self._inertial_offset(ref.body)
            base = compose(frame, com)
            pb.resetBasePositionAndOrientation(
                ref.body, base.position, base.quaternion, physicsClientId=self.client
            )
            pb.resetBaseVelocity(ref.body, (0, 0, 0), (0, 0, 0), physicsClientId=self.client)

    def solid_pose(self, robot: int, solid: str) -> Pose3D:
        """World pose of a robot solid's frame (its body origin) as PyBullet has it now."""
        ref = self._solids[(robot, solid)]
        if ref.link == -1:
            pos, orn = pb.getBasePositionAndOrientation(ref.body, physicsClientId=self.client)
            frame = compose(
                Pose3D(position=pos, quaternion=orn), _inverse(self._inertial_offset(ref.body))
            )
        else:
            state = pb.getLinkState(
                ref.body, ref.link, computeForwardKinematics=True, physicsClientId=self.client
            )
            frame = Pose3D(position=state[4], quaternion=state[5])
        return compose(frame, ref.offset)

    def camera_pose(self) -> Pose3D:
        """World pose of the camera frame now (optical axis local +z, image up local +y)."""
        mount = self.scene.camera
        if mount is None:
            raise ValueError(f"scene {self.scene.folder} has no <camera> shell")
        return compose(self.solid_pose(mount.robot, mount.body), mount.pose)

    def render(self, pose: Pose2D | None = None) -> np.ndarray:
        """Robot camera image, with the camera robot placed at `pose` as SimTwo would.

        pose: main body x, y in metres and theta in radians (CCW, SimTwo world frame), as
        GetRobotPos2D reports; None renders the robot where it is.
        Returns: RGB uint8 array of shape (height, width, 3), row 0 at the top.
        """
        if pose is not None:
            self.set_robot_pose(self.camera_robot, pose)
        return self.render_from(self.camera_pose())

    def render_from(
        self,
        camera: Pose3D,
        model: CameraModel | None = None,
        window: tuple[int, int, int, int] | None = None,
    ) -> np.ndarray:
        """Image seen from an arbitrary camera frame.

        model: the intrinsics and size (default: the world's camera). window: (column, row,
        width, height) of a part of that frame to render alone, pixels; with TinyRenderer
        the part's pixels are exactly those the whole frame would have there.
        Returns: RGB uint8 array of shape (height, width, 3) of the frame or window.
        """
        return self.render_with_bodies(camera, model, window)[0]

    def render_with_bodies(
        self,
        camera: Pose3D,
        model: CameraModel | None = None,
        window: tuple[int, int, int, int] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """`render_from`, and which PyBullet body each pixel shows (int32, -1 for none; with
        `supersample`, the body at the sample nearest each pixel's centre)."""
        model = model or self.camera
        k = self.supersample
        if k == 1:
            return self._render_exact(camera, model, window)
        u0, v0, w, h = window or (0, 0, model.width, model.height)
        fine = model.resized(model.width * k, model.height * k)
        rgb, bodies = self._render_exact(camera, fine, (u0 * k, v0 * k, w * k, h * k))
        # An integer factor makes INTER_AREA the exact mean of each k × k block.
        rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        return rgb, np.ascontiguousarray(bodies[k // 2 :: k, k // 2 :: k])

    def _render_exact(
        self,
        camera: Pose3D,
        model: CameraModel,
        window: tuple[int, int, int, int] | None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sample per pixel of `model`'s frame (or of its `window`)."""
        u0, v0, w, h = window or (0, 0, model.width, model.height)
        options = self.image_options
        if model is not self.camera or window is not None:
            projection = model.projection_matrix(self._pixel_shift, window)
            options = {**options, "projectionMatrix": projection}
        quiet = quiet_stdout() if self._plugin is not None else contextlib.nullcontext()
        with quiet:  # the EGL plugin chatters on stdout
            _, _, rgba, _, seg = pb.getCameraImage(w, h, viewMatrix=view_matrix(camera), **options)
        rgba = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4))
        empty = np.asarray(seg).reshape(h, w) < 0
        if empty.any():
            right, down = self._rays(model)
            self._fill_background(
                rgba.view(np.uint32).reshape(h, w),
                empty,
                camera,
                right[u0 : u0 + w],
                down[v0 : v0 + h],
            )
        # PyBullet packs the link into the high bits: keep the body.
        bodies = np.where(empty, -1, np.asarray(seg).reshape(h, w) & ((1 << 24) - 1))
        return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), bodies

    def _rays(self, model: CameraModel) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame ray components per column and row (image right = local -x, down = -y)."""
        key = (model.focal_length, model.width, model.height)
        if key not in self._ray_cache:
            right = -(np.arange(model.width) - (model.width / 2 - 0.5)) / model.fx
            down = -(np.arange(model.height) - (model.height / 2 - 0.5)) / model.fy
            self._ray_cache[key] = (right.astype(np.float32), down.astype(np.float32))
        return self._ray_cache[key]

    def _fill_background(
        self,
        pixels: np.ndarray,
        empty: np.ndarray,
        camera: Pose3D,
        right: np.ndarray,
        down: np.ndarray,
    ) -> None:
        """Paint SimTwo's floor plane and sky where no object was hit (`empty`).

        pixels: the RGBA image viewed as one uint32 per pixel (one store per pixel).
        Drawing the 24 m floor as geometry doubles TinyRenderer's fill cost; a pixel whose
        ray points downwards sees the (flat, uniformly lit) floor instead, else the sky.
        """
        r = rotation(camera).astype(np.float32)
        ray_z = r[2, 0] * right[None, :] + r[2, 1] * down[:, None] + r[2, 2]
        floor = ray_z < 0
        pixels[empty & floor] = self._floor_rgba
        pixels[empty & ~floor] = self._sky_rgba

    # --- building -----------------------------------------------------------------------

    def _load_egl(self) -> None:
        egl = importlib.util.find_spec("eglRenderer")
        if egl is None or egl.origin is None:
            raise RuntimeError("renderer 'egl': PyBullet's eglRenderer plugin is not installed")
        with quiet_stdout():  # the plugin reports its OpenGL driver on stdout
            self._plugin = pb.loadPlugin(
                egl.origin, "_eglRendererPlugin", physicsClientId=self.client
            )
        if self._plugin < 0:
            raise RuntimeError("renderer 'egl': PyBullet could not load the EGL plugin")

    def _build(self) -> None:
        c = self.client
        # The floor is drawn analytically (see `render_from`); this body only collides. A
        # tiny visual keeps PyBullet from drawing the collision plane itself.
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        dot = pb.createVisualShape(pb.GEOM_SPHERE, radius=1e-6, physicsClientId=c)
        floor = pb.createMultiBody(0, plane, dot, basePosition=(0.0, 0.0, -1e-3),
                                   physicsClientId=c)  # fmt: skip
        self._static_bodies.append(floor)
        for ob in self.scene.obstacles:
            if not _solid_size(ob.shape):
                continue  # zero-size: nothing to draw or to collide with (the loader warned)
            part = _Part(ob.shape, Pose3D(), ob.look)
            body = pb.createMultiBody(
                0,
                self._collision([part]),
                self._visual([part]),
                basePosition=ob.pose.position,
                baseOrientation=ob.pose.quaternion,
                physicsClientId=c,
            )
            self._apply_textures(body, -1, [part])
            self._obstacle_bodies[ob.name] = body
            self._static_bodies.append(body)
        for t in self.scene.tracks:
            self._track(t)
        for i, robot in enumerate(self.scene.robots):
            self._robot_bodies.append(self._robot(i, robot) if robot.solids else [])
        for thing in self.scene.things:
            self._free_solid(-1, thing)

    def _texture_id(self, texture: Texture | None) -> int | None:
        if texture is None or texture.path is None:
            return None
        if texture.path not in self._textures:
            image = read_texture(texture.path)
            if image is None:
                return None
            # PyBullet silently ignores 1-bit PNGs: hand it 8-bit RGB always.
            file = Path(self._tmp.name) / f"texture{len(self._textures)}.png"
            cv2.imwrite(str(file), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            self._textures[texture.path] = pb.loadTexture(str(file), physicsClientId=self.client)
        return self._textures[texture.path]

    def _mesh_file(self, part: _Part) -> str:
        """An OBJ of a textured cuboid with SimTwo's object-linear texture coordinates."""
        sx, sy, sz = (v / 2 for v in part.shape.size)
        scale = part.look.texture.scale
        lines = []
        faces = []
        n = 0
        # Each face: its normal and four corners counter-clockwise seen from outside.
        for normal, corners in _box_faces(sx, sy, sz):
            lines.append(f"vn {normal[0]} {normal[1]} {normal[2]}")
            ni = len([ln for ln in lines if ln.startswith("vn")])
            for x, y, z in corners:
                s, t = texture_coords(np.array(x), np.array(y), scale)
                lines.append(f"v {x:.9g} {y:.9g} {z:.9g}")
                lines.append(f"vt {float(s):.9g} {float(t):.9g}")
            base = n + 1
            faces.append(
                f"f {base}/{base}/{ni} {base + 1}/{base + 1}/{ni} {base + 2}/{base + 2}/{ni}"
            )
            faces.append(
                f"f {base}/{base}/{ni} {base + 2}/{base + 2}/{ni} {base + 3}/{base + 3}/{ni}"
            )
            n += 4
        self._meshes += 1
        file = Path(self._tmp.name) / f"box{self._meshes}.obj"
        file.write_text("\n".join(lines + faces) + "\n")
        return str(file)

    def _visual(self, parts: list[_Part]) -> int:
        if not parts:
            return -1
        kwargs: dict[str, list] = {
            "shapeTypes": [], "halfExtents": [], "radii": [], "lengths": [], "fileNames": [],
            "meshScales": [], "rgbaColors": [], "visualFramePositions": [],
            "visualFrameOrientations": [],
        }  # fmt: skip
        for part in parts:
            textured = self._texture_id(part.look.texture) is not None
            kind = "mesh" if textured and part.shape.kind == "cuboid" else part.shape.kind
            kwargs["shapeTypes"].append(
                {"cuboid": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE,
                 "mesh": pb.GEOM_MESH}[kind]
            )  # fmt: skip
            sx, sy, sz = part.shape.size
            kwargs["halfExtents"].append([sx / 2, sy / 2, sz / 2])
            kwargs["radii"].append(sx / 2)
            kwargs["lengths"].append(sz)
            kwargs["fileNames"].append(self._mesh_file(part) if kind == "mesh" else "")
            kwargs["meshScales"].append([1.0, 1.0, 1.0])
            kwargs["rgbaColors"].append(list(part.look.color))
            kwargs["visualFramePositions"].append(list(part.frame.position))
            kwargs["visualFrameOrientations"].append(list(part.frame.quaternion))
        return pb.createVisualShapeArray(physicsClientId=self.client, **kwargs)

    def _collision(self, parts: list[_Part]) -> int:
        solid = [p for p in parts if p.collides]
        if not solid:
            return -1
        kinds = {"cuboid": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE}
        return pb.createCollisionShapeArray(
            shapeTypes=[kinds[p.shape.kind] for p in solid],
            halfExtents=[[v / 2 for v in p.shape.size] for p in solid],
            radii=[p.shape.size[0] / 2 for p in solid],
            lengths=[p.shape.size[2] for p in solid],
            collisionFramePositions=[list(p.frame.position) for p in solid],
            collisionFrameOrientations=[list(p.frame.quaternion) for p in solid],
            physicsClientId=self.client,
        )

    def _apply_textures(self, body: int, link: int, parts: list[_Part]) -> None:
        for index, part in enumerate(parts):
            tex = self._texture_id(part.look.texture)
            if tex is not None and part.shape.kind == "cuboid":
                pb.changeVisualShape(
                    body, link, shapeIndex=index, textureUniqueId=tex, physicsClientId=self.client
                )

    def _track(self, track) -> None:
        vertices: list[list[float]] = []
        indices: list[int] = []
        # Drawings lie on the floor; lift them a little so they win the depth test.
        z = track.z + 2e-4
        for poly in track.polygons:
            pts = _ccw(poly)
            start = len(vertices)
            vertices.extend([x, y, z] for x, y in pts)
            for k in range(1, len(pts) - 1):
                indices.extend([start, start + k, start + k + 1])
        if not indices:
            return
        vis = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=vertices,
            indices=indices,
            normals=[[0.0, 0.0, 1.0]] * len(vertices),
            rgbaColor=list(track.color),
            physicsClientId=self.client,
        )
        pb.createMultiBody(0, -1, vis, physicsClientId=self.client)

    def _solid_parts(self, robot: Robot | None, solid: Solid) -> list[_Part]:
        """The solid's shape, its shells and the joint markers SimTwo draws on it."""
        parts = [_Part(solid.shape, Pose3D(position=solid.shape_offset), solid.look)]
        if robot is not None:
            parts += [_Part(s.shape, s.pose, s.look) for s in robot.shells if s.body == solid.name]
            parts += self._joint_markers(robot, solid)
        return [p for p in parts if _solid_size(p.shape)]  # the loader warned about the others

    def _joint_markers(self, robot: Robot, solid: Solid) -> list[_Part]:
        parts = []
        to_body = _inverse(solid.pose)
        for j in robot.joints:
            if j.body1 != solid.name or j.draw is None or j.draw[0] <= 0:
                continue
            radius, height, color = j.draw
            # A cylinder along the joint axis at the anchor; drawn, never colliding.
            marker = compose(to_body, pose_from(_frame_along(np.asarray(j.axis)), j.anchor))
            shape = Shape(kind="cylinder", size=(2 * radius, 2 * radius, height))
            parts.append(_Part(shape, marker, Look(color=color), collides=False))
        return parts

    def _body_mass(self, robot: Robot | None, solid: Solid) -> float:
        extra = sum(s.mass for s in robot.shells if s.body == solid.name) if robot else 0.0
        return solid.mass + extra

    def _free_solid(self, robot_index: int, solid: Solid) -> int:
        robot = self.scene.robots[robot_index] if robot_index >= 0 else None
        parts = self._solid_parts(robot, solid)
        body = pb.createMultiBody(
            self._body_mass(robot, solid),
            self._collision(parts),
            self._visual(parts),
            basePosition=solid.pose.position,
            baseOrientation=solid.pose.quaternion,
            physicsClientId=self.client,
        )
        self._apply_textures(body, -1, parts)
        if robot_index >= 0:
            self._solids[(robot_index, solid.name)] = _SolidRef(body, -1, Pose3D())
        return body

    def _robot(self, index: int, robot: Robot) -> list[int]:
        """The robot as multibodies: one tree per group of solids joined by joints."""
        by_name = {s.name: s for s in robot.solids}
        placed: set[str] = set()
        bodies: list[int] = []
        roots = [robot.main_body] + [s for s in robot.solids if s is not robot.main_body]
        for root in roots:
            if root.name in placed:
                continue
            tree = _tree(root.name, robot.joints)
            placed.update(name for name, _ in tree)
            placed.add(root.name)
            if not tree:
                bodies.append(self._free_solid(index, root))
                continue
            bodies.append(self._multibody(index, robot, root, tree, by_name))
        return bodies

    def _multibody(
        self,
        index: int,
        robot: Robot,
        root: Solid,
        tree: list[tuple[str, Joint]],
        by_name: dict[str, Solid],
    ) -> int:
        link_index: dict[str, int] = {root.name: -1}
        frames: dict[str, Pose3D] = {root.name: root.pose}
        fields: dict[str, list] = {k: [] for k in (
            "linkMasses", "linkCollisionShapeIndices", "linkVisualShapeIndices", "linkPositions",
            "linkOrientations", "linkInertialFramePositions", "linkInertialFrameOrientations",
            "linkParentIndices", "linkJointTypes", "linkJointAxis",
        )}  # fmt: skip
        link_parts: list[list[_Part]] = []
        for name, joint in tree:
            solid = by_name[name]
            parent = joint.body2 if joint.body1 == name else joint.body1
            r = rotation(solid.pose)
            pivot = _pivot(solid, joint)
            frame = pose_from(r, pivot)  # the link frame: at the joint, with the solid's axes
            offset = compose(_inverse(frame), solid.pose)  # the solid's frame in the link frame
            parts = [
                _Part(p.shape, compose(offset, p.frame), p.look)
                for p in self._solid_parts(robot, solid)
            ]
            rel = compose(_inverse(frames[parent]), frame)
            axis = r.T @ np.asarray(joint.axis)
            if joint.body1 != name:  # SimTwo measures body1 relative to body2
                axis = -axis
            fields["linkMasses"].append(self._body_mass(robot, solid))
            fields["linkCollisionShapeIndices"].append(self._collision(parts))
            fields["linkVisualShapeIndices"].append(self._visual(parts))
            fields["linkPositions"].append(list(rel.position))
            fields["linkOrientations"].append(list(rel.quaternion))
            fields["linkInertialFramePositions"].append(list(offset.position))
            fields["linkInertialFrameOrientations"].append([0.0, 0.0, 0.0, 1.0])
            fields["linkParentIndices"].append(link_index[parent] + 1)
            fields["linkJointTypes"].append(_JOINTS[joint.type])
            fields["linkJointAxis"].append(axis.tolist())
            link_index[name] = len(link_parts)
            frames[name] = frame
            link_parts.append(parts)
            self._solids[(index, name)] = _SolidRef(-1, len(link_parts) - 1, offset)
        base_parts = self._solid_parts(robot, root)
        body = pb.createMultiBody(
            self._body_mass(robot, root),
            self._collision(base_parts),
            self._visual(base_parts),
            basePosition=root.pose.position,
            baseOrientation=root.pose.quaternion,
            physicsClientId=self.client,
            **fields,
        )
        self._apply_textures(body, -1, base_parts)
        for link, parts in enumerate(link_parts):
            self._apply_textures(body, link, parts)
        self._solids[(index, root.name)] = _SolidRef(body, -1, Pose3D())
        for link, (_, joint) in enumerate(tree):
            self._joint_links[(index, joint.name)] = (body, link)
        for (ri, name), ref in list(self._solids.items()):
            if ri == index and ref.body == -1:
                self._solids[(ri, name)] = _SolidRef(body, ref.link, ref.offset)
        return body

    def _inertial_offset(self, body: int) -> Pose3D:
        """The base's centre-of-mass frame in its link frame (fixed once the body exists)."""
        if body not in self._com:
            info = pb.getDynamicsInfo(body, -1, physicsClientId=self.client)
            self._com[body] = Pose3D(position=info[3], quaternion=info[4])
        return self._com[body]

    def start_pose(self, robot: int | None = None) -> Pose2D:
        """The start pose (GetRobotPos2D at t = 0) of a robot, the camera robot by default."""
        return start_pose(self.scene.robots[self.camera_robot if robot is None else robot])


def _packed(rgb: np.ndarray) -> np.uint32:
    """An RGB colour (0-255) as one opaque RGBA pixel in a uint32."""
    pixel = np.array([*np.clip(np.round(rgb), 0, 255), 255], dtype=np.uint8)
    return pixel.view(np.uint32)[0]


def _solid_size(shape: Shape) -> bool:
    """Whether a shape has volume (PyBullet refuses zero radii and extents)."""
    return min(shape.size) > 0


def _frame_along(axis: np.ndarray) -> np.ndarray:
    """A rotation whose local z axis is `axis` (a unit vector)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def _inverse(pose: Pose3D) -> Pose3D:
    r = rotation(pose).T
    return pose_from(r, -r @ np.asarray(pose.position))


def _pivot(solid: Solid, joint: Joint) -> np.ndarray:
    """The point of the joint axis nearest the solid's origin (any axis point is a pivot)."""
    anchor = np.asarray(joint.anchor)
    if joint.type not in ("Hinge", "Universal"):
        return anchor
    axis = np.asarray(joint.axis)
    p = np.asarray(solid.pose.position)
    return anchor + axis * float(np.dot(p - anchor, axis))


def _tree(root: str, joints: tuple[Joint, ...]) -> list[tuple[str, Joint]]:
    """Solids reachable from `root` through joints, parents first, with the joint used."""
    out: list[tuple[str, Joint]] = []
    seen = {root}
    queue = deque([root])
    while queue:
        current = queue.popleft()
        for j in joints:
            if None in (j.body1, j.body2) or current not in (j.body1, j.body2):
                continue
            other = j.body2 if j.body1 == current else j.body1
            if other in seen:
                continue
            seen.add(other)
            out.append((other, j))
            queue.append(other)
    return out


def _ccw(poly: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    area = sum(
        x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(poly, poly[1:] + poly[:1], strict=True)
    )
    return list(poly) if area >= 0 else list(reversed(poly))


def _box_faces(sx: float, sy: float, sz: float):
    """The six faces of a box of half extents (sx, sy, sz): (normal, CCW corners)."""
    return [
        ((0, 0, 1), [(-sx, -sy, sz), (sx, -sy, sz), (sx, sy, sz), (-sx, sy, sz)]),
        ((0, 0, -1), [(-sx, -sy, -sz), (-sx, sy, -sz), (sx, sy, -sz), (sx, -sy, -sz)]),
        ((1, 0, 0), [(sx, -sy, -sz), (sx, sy, -sz), (sx, sy, sz), (sx, -sy, sz)]),
        ((-1, 0, 0), [(-sx, -sy, -sz), (-sx, -sy, sz), (-sx, sy, sz), (-sx, sy, -sz)]),
        ((0, 1, 0), [(-sx, sy, -sz), (-sx, sy, sz), (sx, sy, sz), (sx, sy, -sz)]),
        ((0, -1, 0), [(-sx, -sy, -sz), (sx, -sy, -sz), (sx, -sy, sz), (-sx, -sy, sz)]),
    ]
