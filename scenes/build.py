"""Building a scene model's PyBullet bodies: floor, obstacles, floor drawings, robots, things.

Each robot becomes one multibody per group of solids joined by joints (the main body's group
first), its links' joints measured as SimTwo measures them. A group with a joint to the
static world (SimTwo's ``B2='0'``) is a multibody on a fixed, massless base at the world: the
solid so joined is its first link. Textured cuboids are drawn as OBJ meshes written to a
scratch folder, so that they carry SimTwo's texture coordinates.

Every drawn part is remembered by a visual key, so that a script can recolour it: ("solid",
robot, name), ("shell", robot, shell index), ("thing", index), ("obstacle", index); its value
is the (body, link, visual shape index) PyBullet draws it with.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Hashable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from scenes._pybullet import pb
from scenes.meshes import box_obj, track_triangles
from scenes.model import (
    Joint,
    Look,
    Obstacle,
    Pose3D,
    Robot,
    Scene,
    Shape,
    Solid,
    Texture,
    TrackShape,
)
from scenes.textures import read_texture
from scenes.transforms import compose, frame_along, inverse, pose_from, rotation

log = logging.getLogger(__name__)

_JOINTS = {
    "Hinge": pb.JOINT_REVOLUTE,
    "Slider": pb.JOINT_PRISMATIC,
    "Fixed": pb.JOINT_FIXED,
    "Ball": pb.JOINT_SPHERICAL,
    "Universal": pb.JOINT_SPHERICAL,  # PyBullet has no universal joint
}
_GEOMS = {"cuboid": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE}
_OPEN_LIMIT = 1e6  # rad or m: a side of a joint's range that ODE leaves open
MESH_SUFFIXES = (".obj", ".stl")  # the mesh files PyBullet draws

VisualKey = Hashable
Visual = tuple[int, int, int]  # (body, link (-1 for a base), visual shape index)


@dataclass(frozen=True, slots=True)
class SolidRef:
    """Where a solid lives in PyBullet: body id, link (-1 = base) and frame offset.

    offset: the solid's frame relative to the PyBullet link frame.
    """

    body: int
    link: int
    offset: Pose3D


@dataclass(frozen=True, slots=True)
class SceneBodies:
    """The PyBullet bodies of a scene, by what they are in the scene model.

    static: the floor plane and every obstacle; obstacles: by `Obstacle.name`; robots: the
    multibodies of each robot, in `Scene.robots` order; solids and joint_links: by (robot
    index, name), joint_links giving the (body, link) whose joint is that joint. things: the
    body of each of `Scene.things`, in order; obstacle_ids: the body of each of
    `Scene.obstacles`, in order, None for one without volume (it has no body); visuals: by
    visual key (module docstring); anchored: the robot multibodies whose base is a massless
    anchor fixed at the world, their link 0 being the solid joined to the world, at the
    anchor when the joint is at 0.
    """

    static: tuple[int, ...]
    obstacles: dict[str, int]
    robots: tuple[tuple[int, ...], ...]
    solids: dict[tuple[int, str], SolidRef]
    joint_links: dict[tuple[int, str], tuple[int, int]]
    things: tuple[int, ...] = ()
    obstacle_ids: tuple[int | None, ...] = ()
    visuals: dict[VisualKey, Visual] = field(default_factory=dict)
    anchored: frozenset[int] = frozenset()


def build_bodies(scene: Scene, client: int, scratch: Path) -> SceneBodies:
    """Create every body of `scene` in PyBullet client `client`, in a fixed order (the same
    scene gives the same body ids). scratch: a folder for the texture and mesh files PyBullet
    loads, which must outlive the client's use of them."""
    return Builder(scene, client, scratch).build()


@dataclass(frozen=True, slots=True)
class _Part:
    """One drawn and colliding piece of a body, in the body's PyBullet frame; key: what a
    script calls it (module docstring), None for joint markers."""

    shape: Shape
    frame: Pose3D
    look: Look
    collides: bool = True
    key: VisualKey | None = None


class Builder:
    """The bodies of one scene as they are created, with the textures loaded so far.

    `build` makes the scene's bodies; `thing` and `added_obstacle` make those a script adds
    or rebuilds later. One builder serves a world for its whole life, so that its texture
    and mesh files all go to its scratch folder, numbered on, and each texture file is
    loaded into PyBullet once.
    """

    def __init__(self, scene: Scene, client: int, scratch: Path) -> None:
        self.scene = scene
        self.client = client
        self.scratch = scratch
        self.textures: dict[Path, int] = {}
        self.meshes = 0
        self.solids: dict[tuple[int, str], SolidRef] = {}
        self.joint_links: dict[tuple[int, str], tuple[int, int]] = {}
        self.visuals: dict[VisualKey, Visual] = {}
        self.anchored: set[int] = set()

    def build(self) -> SceneBodies:
        c = self.client
        # The floor is drawn analytically (`scenes.rendering`); this body only collides. A
        # tiny visual keeps PyBullet from drawing the collision plane itself.
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        dot = pb.createVisualShape(pb.GEOM_SPHERE, radius=1e-6, physicsClientId=c)
        floor = pb.createMultiBody(0, plane, dot, basePosition=(0.0, 0.0, -1e-3),
                                   physicsClientId=c)  # fmt: skip
        static = [floor]
        obstacles: dict[str, int] = {}
        ids: list[int | None] = []
        for i, ob in enumerate(self.scene.obstacles):
            if not ob.shape.has_volume:
                ids.append(None)  # nothing to draw or to collide with (the loader warned)
                continue
            body = self.obstacle(ob, ("obstacle", i))
            obstacles[ob.name] = body
            ids.append(body)
            static.append(body)
        for t in self.scene.tracks:
            self.track(t)
        robots = tuple(
            tuple(self.robot(i, robot)) if robot.solids else ()
            for i, robot in enumerate(self.scene.robots)
        )
        things = tuple(
            self.free_solid(-1, thing, ("thing", i)) for i, thing in enumerate(self.scene.things)
        )
        return SceneBodies(tuple(static), obstacles, robots, dict(self.solids),
                           dict(self.joint_links), things, tuple(ids), dict(self.visuals),
                           frozenset(self.anchored))  # fmt: skip

    def thing(
        self, solid: Solid, key: VisualKey, *, mesh: Path | None = None, scale: float = 1.0
    ) -> tuple[int, Visual | None]:
        """A free body for `solid` (a thing added by a script, or rebuilt to show a mesh), at
        `solid.pose`: its body id and the visual of its shape under `key` (None when not
        drawn). mesh: an OBJ or STL file drawn instead of the shape, scaled by `scale`."""
        body = self.free_solid(-1, solid, key, mesh=mesh, mesh_scale=scale)
        return body, self.visuals.pop(key, None)  # the world keeps it from here on

    def added_obstacle(self, obstacle: Obstacle, key: VisualKey) -> tuple[int, Visual | None]:
        """A static body for an obstacle a script adds: its body id and visual under `key`."""
        body = self.obstacle(obstacle, key)
        return body, self.visuals.pop(key, None)

    def obstacle(self, ob: Obstacle, key: VisualKey) -> int:
        part = _Part(ob.shape, Pose3D(), ob.look, key=key)
        body = pb.createMultiBody(
            0,
            self.collision([part]),
            self.visual([part]),
            basePosition=ob.pose.position,
            baseOrientation=ob.pose.quaternion,
            physicsClientId=self.client,
        )
        self.apply_textures(body, -1, [part])
        self.record_visuals(body, -1, [part])
        return body

    def texture_id(self, texture: Texture | None) -> int | None:
        if texture is None or texture.path is None:
            return None
        if texture.path not in self.textures:
            image = read_texture(texture.path)
            if image is None:
                return None
            # PyBullet silently ignores 1-bit PNGs: hand it 8-bit RGB always.
            file = self.scratch / f"texture{len(self.textures)}.png"
            cv2.imwrite(str(file), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            self.textures[texture.path] = pb.loadTexture(str(file), physicsClientId=self.client)
        return self.textures[texture.path]

    def mesh_file(self, part: _Part) -> str:
        """An OBJ file of a textured cuboid (`scenes.meshes.box_obj`)."""
        self.meshes += 1
        file = self.scratch / f"box{self.meshes}.obj"
        file.write_text(box_obj(part.shape.size, part.look.texture.scale))
        return str(file)

    def visual(self, parts: list[_Part], mesh: Path | None = None, mesh_scale: float = 1.0) -> int:
        """The parts' visual shape array (shape index = position in `parts`); `mesh`, when
        given, draws the first part as that file."""
        if not parts:
            return -1
        kwargs: dict[str, list] = {
            "shapeTypes": [], "halfExtents": [], "radii": [], "lengths": [], "fileNames": [],
            "meshScales": [], "rgbaColors": [], "visualFramePositions": [],
            "visualFrameOrientations": [],
        }  # fmt: skip
        for index, part in enumerate(parts):
            textured = self.texture_id(part.look.texture) is not None
            boxed = textured and part.shape.kind == "cuboid"
            given = mesh if index == 0 else None
            kwargs["shapeTypes"].append(pb.GEOM_MESH if boxed or given else _GEOMS[part.shape.kind])
            sx, sy, sz = part.shape.size
            kwargs["halfExtents"].append([sx / 2, sy / 2, sz / 2])
            kwargs["radii"].append(part.shape.radius)
            kwargs["lengths"].append(sz)
            name = str(given) if given else self.mesh_file(part) if boxed else ""
            kwargs["fileNames"].append(name)
            kwargs["meshScales"].append([mesh_scale if given else 1.0] * 3)
            kwargs["rgbaColors"].append(list(part.look.color))
            kwargs["visualFramePositions"].append(list(part.frame.position))
            kwargs["visualFrameOrientations"].append(list(part.frame.quaternion))
        return pb.createVisualShapeArray(physicsClientId=self.client, **kwargs)

    def collision(self, parts: list[_Part]) -> int:
        solid = [p for p in parts if p.collides]
        if not solid:
            return -1
        return pb.createCollisionShapeArray(
            shapeTypes=[_GEOMS[p.shape.kind] for p in solid],
            halfExtents=[[v / 2 for v in p.shape.size] for p in solid],
            radii=[p.shape.radius for p in solid],
            lengths=[p.shape.size[2] for p in solid],
            collisionFramePositions=[list(p.frame.position) for p in solid],
            collisionFrameOrientations=[list(p.frame.quaternion) for p in solid],
            physicsClientId=self.client,
        )

    def apply_textures(self, body: int, link: int, parts: list[_Part]) -> None:
        for index, part in enumerate(parts):
            tex = self.texture_id(part.look.texture)
            if tex is not None and part.shape.kind == "cuboid":
                pb.changeVisualShape(
                    body, link, shapeIndex=index, textureUniqueId=tex, physicsClientId=self.client
                )

    def record_visuals(self, body: int, link: int, parts: list[_Part]) -> None:
        for index, part in enumerate(parts):
            if part.key is not None:
                self.visuals[part.key] = (body, link, index)

    def track(self, track: TrackShape) -> None:
        vertices, indices = track_triangles(track)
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

    def solid_parts(self, robot_index: int, solid: Solid, key: VisualKey) -> list[_Part]:
        """The solid's shape, its shells and the joint markers SimTwo draws on it."""
        parts = [_Part(solid.shape, Pose3D(position=solid.shape_offset), solid.look, key=key)]
        if robot_index >= 0:
            robot = self.scene.robots[robot_index]
            parts += [
                _Part(s.shape, s.pose, s.look, key=("shell", robot_index, i))
                for i, s in enumerate(robot.shells)
                if s.body == solid.name
            ]
            parts += _joint_markers(robot, solid)
        return [p for p in parts if p.shape.has_volume]  # the loader warned about the others

    def free_solid(
        self,
        robot_index: int,
        solid: Solid,
        key: VisualKey | None = None,
        *,
        mesh: Path | None = None,
        mesh_scale: float = 1.0,
    ) -> int:
        robot = self.scene.robots[robot_index] if robot_index >= 0 else None
        key = ("solid", robot_index, solid.name) if key is None else key
        parts = self.solid_parts(robot_index, solid, key)
        if mesh is not None and not (parts and parts[0].key == key):
            mesh = None  # a shape without volume has no visual to replace
        body = pb.createMultiBody(
            _body_mass(robot, solid),
            self.collision(parts),
            self.visual(parts, mesh, mesh_scale),
            basePosition=solid.pose.position,
            baseOrientation=solid.pose.quaternion,
            physicsClientId=self.client,
        )
        self.apply_textures(body, -1, parts)
        self.record_visuals(body, -1, parts)
        if robot_index >= 0:
            self.solids[(robot_index, solid.name)] = SolidRef(body, -1, Pose3D())
        return body

    def robot(self, index: int, robot: Robot) -> list[int]:
        """The robot as multibodies: one tree per group of solids joined by joints, on a
        fixed base at the world when the group has a joint to the world."""
        by_name = {s.name: s for s in robot.solids}
        placed: set[str] = set()
        bodies: list[int] = []
        roots = [robot.main_body] + [s for s in robot.solids if s is not robot.main_body]
        for root in roots:
            if root.name in placed:
                continue
            group = {root.name} | {name for name, _ in _tree(root.name, robot.joints)}
            placed.update(group)
            grounded = _world_joints(group, robot.joints)
            for extra in grounded[1:]:
                log.warning("robot %s: joint %s closes a loop through the world; PyBullet "
                            "trees cannot hold it: left out", robot.name, extra.name)  # fmt: skip
            if grounded:
                anchor = by_name[grounded[0].body1]
                tree = _tree(anchor.name, robot.joints)
                bodies.append(self.multibody(index, robot, anchor, tree, by_name, grounded[0]))
                continue
            tree = _tree(root.name, robot.joints)
            if not tree:
                bodies.append(self.free_solid(index, root))
                continue
            bodies.append(self.multibody(index, robot, root, tree, by_name))
        return bodies

    def multibody(
        self,
        index: int,
        robot: Robot,
        root: Solid,
        tree: list[tuple[str, Joint]],
        by_name: dict[str, Solid],
        world: Joint | None = None,
    ) -> int:
        """The tree of solids under `root` as one multibody. With `world` (root's joint to
        the world) the base is a massless anchor at that joint and root is link 0."""
        links = ([(root.name, world)] if world is not None else []) + tree
        base_name = None if world is not None else root.name  # None: the world anchor
        if world is not None:
            base_frame = pose_from(rotation(root.pose), _pivot(root, world))
            base_parts: list[_Part] = []
        else:
            base_frame = root.pose
            base_parts = self.solid_parts(index, root, ("solid", index, root.name))
        link_index: dict[str | None, int] = {base_name: -1}
        frames: dict[str | None, Pose3D] = {base_name: base_frame}
        fields: dict[str, list] = {k: [] for k in (
            "linkMasses", "linkCollisionShapeIndices", "linkVisualShapeIndices", "linkPositions",
            "linkOrientations", "linkInertialFramePositions", "linkInertialFrameOrientations",
            "linkParentIndices", "linkJointTypes", "linkJointAxis",
        )}  # fmt: skip
        link_parts: list[list[_Part]] = []
        for name, joint in links:
            solid = by_name[name]
            parent = joint.body2 if joint.body1 == name else joint.body1
            r = rotation(solid.pose)
            frame = pose_from(r, _pivot(solid, joint))  # at the joint, with the solid's axes
            offset = compose(inverse(frame), solid.pose)  # the solid's frame in the link frame
            parts = [
                _Part(p.shape, compose(offset, p.frame), p.look, p.collides, p.key)
                for p in self.solid_parts(index, solid, ("solid", index, name))
            ]
            rel = compose(inverse(frames[parent]), frame)
            axis = r.T @ np.asarray(joint.axis)
            if joint.body1 != name:  # SimTwo measures body1 relative to body2
                axis = -axis
            fields["linkMasses"].append(_body_mass(robot, solid))
            fields["linkCollisionShapeIndices"].append(self.collision(parts))
            fields["linkVisualShapeIndices"].append(self.visual(parts))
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
            self.solids[(index, name)] = SolidRef(-1, len(link_parts) - 1, offset)
        body = pb.createMultiBody(
            0.0 if world is not None else _body_mass(robot, root),
            self.collision(base_parts),
            self.visual(base_parts),
            basePosition=base_frame.position,
            baseOrientation=base_frame.quaternion,
            physicsClientId=self.client,
            **fields,
        )
        self.apply_textures(body, -1, base_parts)
        self.record_visuals(body, -1, base_parts)
        for link, parts in enumerate(link_parts):
            self.apply_textures(body, link, parts)
            self.record_visuals(body, link, parts)
        if world is None:
            self.solids[(index, root.name)] = SolidRef(body, -1, Pose3D())
        else:
            self.anchored.add(body)
        for link, (_, joint) in enumerate(links):
            self.joint_links[(index, joint.name)] = (body, link)
            self.limit(body, link, joint)
        # The links were recorded before their multibody existed: give them its id.
        for (ri, name), ref in list(self.solids.items()):
            if ri == index and ref.body == -1:
                self.solids[(ri, name)] = SolidRef(body, ref.link, ref.offset)
        return body

    def limit(self, body: int, link: int, joint: Joint) -> None:
        """ODE's stops of a hinge or slider as PyBullet joint limits (rad or m, SimTwo's
        measure, which is the link's joint coordinate)."""
        if joint.limits is None or joint.type not in ("Hinge", "Slider"):
            return
        lo, hi = (max(min(v, _OPEN_LIMIT), -_OPEN_LIMIT) for v in joint.limits)
        if math.isfinite(joint.limits[0]) or math.isfinite(joint.limits[1]):
            pb.changeDynamics(body, link, jointLowerLimit=lo, jointUpperLimit=hi,
                              physicsClientId=self.client)  # fmt: skip


def _joint_markers(robot: Robot, solid: Solid) -> list[_Part]:
    """The cylinders SimTwo draws along the axes of the joints whose body1 is `solid`, in
    the solid's frame."""
    parts = []
    to_body = inverse(solid.pose)
    for j in robot.joints:
        if j.body1 != solid.name or j.draw is None or j.draw[0] <= 0:
            continue
        radius, height, color = j.draw
        # A cylinder along the joint axis at the anchor; drawn, never colliding.
        marker = compose(to_body, pose_from(frame_along(np.asarray(j.axis)), j.anchor))
        shape = Shape(kind="cylinder", size=(2 * radius, 2 * radius, height))
        parts.append(_Part(shape, marker, Look(color=color), collides=False))
    return parts


def _body_mass(robot: Robot | None, solid: Solid) -> float:
    """The solid's mass with its shells' (kg)."""
    extra = sum(s.mass for s in robot.shells if s.body == solid.name) if robot else 0.0
    return solid.mass + extra


def _pivot(solid: Solid, joint: Joint) -> np.ndarray:
    """The point of the joint axis nearest the solid's origin (any axis point is a pivot)."""
    anchor = np.asarray(joint.anchor)
    if joint.type not in ("Hinge", "Universal"):
        return anchor
    axis = np.asarray(joint.axis)
    p = np.asarray(solid.pose.position)
    return anchor + axis * float(np.dot(p - anchor, axis))


def _world_joints(group: set[str], joints: tuple[Joint, ...]) -> list[Joint]:
    """The joints that tie a solid of `group` to the static world (SimTwo makes the solid
    body 1 and the world body 2), in the robot file's order."""
    return [j for j in joints if j.body2 is None and j.body1 in group]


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
