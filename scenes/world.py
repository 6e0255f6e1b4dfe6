"""A headless PyBullet world built from a scene model: placing its robots and rendering
their camera (`scenes.build` makes the bodies, `scenes.rendering` the images)."""

from __future__ import annotations

import logging
import math
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from scenes._pybullet import pb
from scenes._quiet import quiet_stdout
from scenes.build import Builder, Visual, VisualKey
from scenes.camera import (
    RENDERERS,
    SIMTWO_HEIGHT,
    SIMTWO_WIDTH,
    CameraModel,
    Renderer,
    check_supersample,
)
from scenes.model import FOCAL_LENGTH, RGBA, Obstacle, Pose2D, Pose3D, Scene, Solid
from scenes.placement import (
    ATTITUDES,
    Attitude,
    camera_mount,
    poses_at,
    set_robot_pos,
    start_pose,
)
from scenes.rendering import (
    RenderSetup,
    Window,
    background,
    check_egl_frames,
    image_options,
    light_direction,
    load_egl,
    pixel_shift,
    render,
)
from scenes.transforms import compose, inverse, pose_from, rot_z, rotation, yaw

log = logging.getLogger(__name__)

_SETTLE_S = 1.0  # s of physics for a robot to come to rest (`World.rest_offset`)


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
        width: int = SIMTWO_WIDTH,
        height: int = SIMTWO_HEIGHT,
        renderer: Renderer = "tiny",
        shadows: bool = False,
        attitude: Attitude = "placed",
        supersample: int = 1,
    ) -> None:
        if renderer not in RENDERERS:
            raise ValueError(f"unknown renderer {renderer!r}; choose 'tiny' or 'egl'")
        if attitude not in ATTITUDES:
            raise ValueError(f"unknown attitude {attitude!r}; choose one of {ATTITUDES}")
        self.attitude = attitude
        self.supersample = check_supersample(supersample)
        if renderer == "egl":
            check_egl_frames(supersample, width, height)
        if scene.camera is None:
            log.info("scene %s has no robot camera; render() needs one", scene.folder)
        self.scene = scene
        self.renderer = renderer
        self.shadows = shadows
        focal = scene.camera.focal_length if scene.camera else FOCAL_LENGTH
        self.camera = CameraModel(focal_length=focal).resized(width, height)
        self._tmp = tempfile.TemporaryDirectory(prefix="simtwo-bridge-")
        self._com: dict[int, Pose3D] = {}
        self._rest: dict[int, Pose3D] = {}
        self.client = pb.connect(pb.DIRECT)
        self._plugin: int | None = None
        try:
            if renderer == "egl":
                self._plugin = load_egl(self.client)
            # One builder for the world's life: things and obstacles added or rebuilt later
            # write their files to the same scratch folder and reuse the loaded textures.
            self._builder = Builder(scene, self.client, Path(self._tmp.name))
            self._bodies = self._builder.build()
        except pb.error as e:
            self.close()
            raise RuntimeError(f"PyBullet could not build scene {scene.folder}: {e}") from e
        except Exception:
            self.close()
            raise
        # What scripts add and delete (SimTwo's AddThing*, DeleteObstacle...), in index order;
        # `revision` counts those changes, so that what caches their bodies knows when to look.
        self.revision = 0
        self._things = list(self._bodies.things)
        self._thing_models = list(scene.things[: len(self._things)])  # what each thing is
        self._obstacles = list(self._bodies.obstacle_ids)
        # Things and obstacles are drawn by body, as their indices move when one is deleted.
        self._visuals = dict(self._bodies.visuals)
        for kind, bodies in (("thing", self._things), ("obstacle", self._obstacles)):
            for i, body in enumerate(bodies):
                visual = self._visuals.pop((kind, i), None)
                if visual is not None:
                    self._visuals[(f"{kind}-body", body)] = visual
        light = light_direction(scene.environment)
        self.image_options = image_options(self.client, self.camera, renderer, light, shadows)
        floor, sky = background(scene.environment, light)
        self._setup = RenderSetup(
            client=self.client,
            pixel_shift=pixel_shift(renderer),
            floor=floor,
            sky=sky,
            quiet=self._plugin is not None,  # the EGL plugin chatters on stdout
        )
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
        return self._bodies.obstacles[name]

    def static_bodies(self) -> tuple[int, ...]:
        """PyBullet body ids of everything static: the floor plane and every obstacle (those
        that scripts added too, less those they deleted)."""
        floor = self._bodies.static[0]
        return (floor, *(b for b in self._obstacles if b is not None))

    def obstacle_body_at(self, index: int) -> int | None:
        """PyBullet body of obstacle `index` (`Scene.obstacles` order, then those scripts
        added, less those deleted); None for one without volume, which has no body.
        IndexError when there is no such obstacle."""
        if not 0 <= index < len(self._obstacles):
            raise IndexError(f"no obstacle {index} (there are {len(self._obstacles)})")
        return self._obstacles[index]

    def thing_body(self, index: int) -> int:
        """PyBullet body of thing `index` (`Scene.things` order, then those scripts added,
        less those deleted). IndexError when there is no such thing."""
        if not 0 <= index < len(self._things):
            raise IndexError(f"no thing {index} (there are {len(self._things)})")
        return self._things[index]

    def thing_model(self, index: int) -> Solid:
        """What thing `index` is now: its scene solid, or what a script added or rebuilt it
        as (the pose is the one it was built at)."""
        self.thing_body(index)  # IndexError when there is no such thing
        return self._thing_models[index]

    def thing_count(self) -> int:
        """How many things there are now (GetThingsCount)."""
        return len(self._things)

    def add_thing(self, solid: Solid) -> int:
        """A free body for `solid` at `solid.pose`, appended to the things: its index."""
        body, visual = self._builder.thing(solid, ("added", len(self._visuals)))
        self._things.append(body)
        self._thing_models.append(solid)
        self.revision += 1
        self._set_visual(("thing-body", body), visual)
        return len(self._things) - 1

    def rebuild_thing(
        self, index: int, solid: Solid, mesh: Path | None = None, scale: float = 1.0
    ) -> None:
        """Rebuild thing `index` as `solid` (a new size or colour), drawn as mesh file `mesh`
        (OBJ or STL, scaled by `scale`) when given: PyBullet can neither resize a body's
        shapes nor swap its visual. The new body is where the old one is, moves as it moved
        and keeps its contact friction; the thing keeps its index."""
        old = self.thing_body(index)
        pos, orn = pb.getBasePositionAndOrientation(old, physicsClientId=self.client)
        lin, ang = pb.getBaseVelocity(old, physicsClientId=self.client)
        mu = pb.getDynamicsInfo(old, -1, physicsClientId=self.client)[1]
        placed = replace(solid, pose=Pose3D(position=pos, quaternion=orn))
        body, visual = self._builder.thing(placed, ("added", len(self._visuals)), mesh=mesh,
                                           scale=scale)  # fmt: skip
        pb.resetBaseVelocity(body, lin, ang, physicsClientId=self.client)
        pb.changeDynamics(body, -1, lateralFriction=mu, physicsClientId=self.client)
        self._remove_body(old)
        self._things[index] = body
        self._thing_models[index] = placed
        self.revision += 1
        self._set_visual(("thing-body", body), visual)

    def delete_thing(self, index: int) -> None:
        """Remove thing `index`; the things after it move down one index, as in SimTwo."""
        self._remove_body(self.thing_body(index))
        del self._things[index]
        del self._thing_models[index]
        self.revision += 1

    def add_obstacle(self, obstacle: Obstacle) -> int:
        """A static body for `obstacle`, appended to the obstacles: its index."""
        body, visual = self._builder.added_obstacle(obstacle, ("added", len(self._visuals)))
        self._obstacles.append(body)
        self.revision += 1
        self._set_visual(("obstacle-body", body), visual)
        return len(self._obstacles) - 1

    def delete_obstacle(self, index: int) -> None:
        """Remove obstacle `index`; those after it move down one index, as in SimTwo."""
        body = self.obstacle_body_at(index)
        if body is not None:
            self._remove_body(body)
        del self._obstacles[index]
        self.revision += 1

    def _remove_body(self, body: int) -> None:
        pb.removeBody(body, physicsClientId=self.client)
        self._com.pop(body, None)
        for kind in ("thing-body", "obstacle-body"):  # PyBullet may reuse the id
            self._visuals.pop((kind, body), None)

    def visual(self, key: VisualKey) -> Visual | None:
        """(body, link, visual shape index) drawing the part a script calls `key`: ("solid",
        robot, name), ("shell", robot, shell index), ("thing", index) or ("obstacle",
        index); None when it is not drawn (no volume, or deleted)."""
        kind = key[0] if isinstance(key, tuple) else None
        if kind in ("thing", "obstacle"):
            bodies = self._things if kind == "thing" else self._obstacles
            if not 0 <= key[1] < len(bodies) or bodies[key[1]] is None:
                return None
            return self._visuals.get((f"{kind}-body", bodies[key[1]]))
        return self._visuals.get(key)

    def set_color(self, key: VisualKey, rgba: RGBA) -> None:
        """Draw the part `key` names (`visual`) in colour `rgba` (each in [0, 1]) from now on;
        nothing for a part that is not drawn."""
        visual = self.visual(key)
        if visual is not None:
            body, link, shape = visual
            pb.changeVisualShape(body, link, shapeIndex=shape, rgbaColor=list(rgba),
                                 physicsClientId=self.client)  # fmt: skip

    def _set_visual(self, key: VisualKey, visual: Visual | None) -> None:
        if visual is not None:
            self._visuals[key] = visual

    def solid_link(self, robot: int, solid: str) -> tuple[int, int]:
        """(PyBullet body, link index, −1 for a base) holding robot `robot`'s solid `solid`."""
        ref = self._bodies.solids[(robot, solid)]
        return ref.body, ref.link

    def joint_link(self, robot: int, joint: str) -> tuple[int, int]:
        """(PyBullet body, link index) of robot `robot`'s joint `joint`: the link's joint is
        that joint, its angle measured as SimTwo measures it (body1 relative to body2)."""
        return self._bodies.joint_links[(robot, joint)]

    def robot_bodies(self, robot: int) -> tuple[int, ...]:
        """PyBullet body ids of robot `robot` (one multibody per group of joined solids)."""
        return self._bodies.robots[robot]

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
        return camera_mount(self.scene).robot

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
            tilt = compose(compose(main, rest), inverse(main))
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
            for body in self._bodies.robots[robot]:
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
        rel = compose(inverse(placed), rested)
        r = rotation(rel)
        tilt = rot_z(-yaw(r)) @ r  # roll and pitch only: the heading stays the placement's
        angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(tilt) - 1) / 2))))
        rise = float(rel.position[2])
        if angle > 5.0 or abs(rise) > 0.02:
            log.warning("robot %s does not come to rest on the floor (%.1f°, %.1f mm): "
                        "rendering it as placed", model.name, angle, rise * 1e3)  # fmt: skip
            return Pose3D()
        return pose_from(tilt, (0.0, 0.0, rise))

    def place_solids(self, robot: int, targets: list[Pose3D]) -> None:
        """Move robot `robot`'s solids to `targets` (one world pose per solid, in the robot's
        order, as `scenes.placement` computes them) and stop them: each multibody's base
        moves rigidly, its links keeping their joint angles. A multibody fixed to the world
        moves its anchor with the solid joined to the world (its link 0), as SimTwo
        re-anchors such a joint where its solid now is."""
        model = self.scene.robots[robot]
        for solid, target in zip(model.solids, targets, strict=True):
            ref = self._bodies.solids.get((robot, solid.name))
            anchor = ref is not None and ref.link == 0 and ref.body in self._bodies.anchored
            if ref is None or (ref.link != -1 and not anchor):
                continue  # a link follows its base
            # The link frame where the solid's target puts it; the base's centre of mass in it.
            frame = compose(target, inverse(ref.offset))
            base = compose(frame, self._inertial_offset(ref.body))
            pb.resetBasePositionAndOrientation(
                ref.body, base.position, base.quaternion, physicsClientId=self.client
            )
            pb.resetBaseVelocity(ref.body, (0, 0, 0), (0, 0, 0), physicsClientId=self.client)

    def set_robot_pos(self, robot: int, x: float, y: float, z: float, theta: float) -> None:
        """SimTwo's ``SetRobotPos`` (``TRobot.SetXYZTeta``), at once: every solid to its
        placement turned by `theta` (rad) about the main body, whose zero position moves by
        (x, y, z) (m, world; `scenes.placement.set_robot_pos`) (`place_solids`); every
        velocity to 0; every joint back to angle 0, which is where the solids' placement puts
        the joints (so the next encoder reading jumps, as in SimTwo)."""
        self.place_solids(robot, set_robot_pos(self.scene.robots[robot], x, y, z, theta))
        c = self.client
        for body in self._bodies.robots[robot]:
            for j in range(pb.getNumJoints(body, physicsClientId=c)):
                kind = pb.getJointInfo(body, j, physicsClientId=c)[2]
                if kind in (pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC):
                    pb.resetJointState(body, j, 0.0, 0.0, physicsClientId=c)
                elif kind == pb.JOINT_SPHERICAL:
                    pb.resetJointStateMultiDof(body, j, [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0],
                                               physicsClientId=c)  # fmt: skip

    def solid_pose(self, robot: int, solid: str) -> Pose3D:
        """World pose of a robot solid's frame (its body origin) as PyBullet has it now."""
        ref = self._bodies.solids[(robot, solid)]
        if ref.link == -1:
            pos, orn = pb.getBasePositionAndOrientation(ref.body, physicsClientId=self.client)
            frame = compose(
                Pose3D(position=pos, quaternion=orn), inverse(self._inertial_offset(ref.body))
            )
        else:
            state = pb.getLinkState(
                ref.body, ref.link, computeForwardKinematics=True, physicsClientId=self.client
            )
            frame = Pose3D(position=state[4], quaternion=state[5])
        return compose(frame, ref.offset)

    def camera_pose(self) -> Pose3D:
        """World pose of the camera frame now (optical axis local +z, image up local +y)."""
        mount = camera_mount(self.scene)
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
        window: Window | None = None,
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
        window: Window | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """`render_from`, and which PyBullet body each pixel shows (int32, -1 for none; with
        `supersample`, the body at the sample nearest each pixel's centre)."""
        return render(
            self._setup,
            self.image_options,
            self.camera,
            camera,
            model or self.camera,
            window,
            self.supersample,
        )

    def _inertial_offset(self, body: int) -> Pose3D:
        """The base's centre-of-mass frame in its link frame (fixed once the body exists)."""
        if body not in self._com:
            info = pb.getDynamicsInfo(body, -1, physicsClientId=self.client)
            self._com[body] = Pose3D(position=info[3], quaternion=info[4])
        return self._com[body]

    def start_pose(self, robot: int | None = None) -> Pose2D:
        """The start pose (GetRobotPos2D at t = 0) of a robot, the camera robot by default."""
        return start_pose(self.scene.robots[self.camera_robot if robot is None else robot])
