"""Building a scene model's PyBullet bodies: floor, obstacles, floor drawings, robots, things.

Each robot becomes one multibody per group of solids joined by joints (the main body's group
first), its links' joints measured as SimTwo measures them. Textured cuboids are drawn as OBJ
meshes written to a scratch folder, so that they carry SimTwo's texture coordinates.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from scenes._pybullet import pb
from scenes.meshes import box_obj, track_triangles
from scenes.model import Joint, Look, Pose3D, Robot, Scene, Shape, Solid, Texture, TrackShape
from scenes.textures import read_texture
from scenes.transforms import compose, frame_along, inverse, pose_from, rotation

_JOINTS = {
    "Hinge": pb.JOINT_REVOLUTE,
    "Slider": pb.JOINT_PRISMATIC,
    "Fixed": pb.JOINT_FIXED,
    "Ball": pb.JOINT_SPHERICAL,
    "Universal": pb.JOINT_SPHERICAL,  # PyBullet has no universal joint
}
_GEOMS = {"cuboid": pb.GEOM_BOX, "cylinder": pb.GEOM_CYLINDER, "sphere": pb.GEOM_SPHERE}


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
    index, name), joint_links giving the (body, link) whose joint is that joint.
    """

    static: tuple[int, ...]
    obstacles: dict[str, int]
    robots: tuple[tuple[int, ...], ...]
    solids: dict[tuple[int, str], SolidRef]
    joint_links: dict[tuple[int, str], tuple[int, int]]


def build_bodies(scene: Scene, client: int, scratch: Path) -> SceneBodies:
    """Create every body of `scene` in PyBullet client `client`, in a fixed order (the same
    scene gives the same body ids). scratch: a folder for the texture and mesh files PyBullet
    loads, which must outlive the client's use of them."""
    return _Builder(scene, client, scratch).build()


@dataclass(frozen=True, slots=True)
class _Part:
    """One drawn and colliding piece of a body, in the body's PyBullet frame."""

    shape: Shape
    frame: Pose3D
    look: Look
    collides: bool = True


class _Builder:
    """The bodies of one scene as they are created, with the textures loaded so far."""

    def __init__(self, scene: Scene, client: int, scratch: Path) -> None:
        self.scene = scene
        self.client = client
        self.scratch = scratch
        self.textures: dict[Path, int] = {}
        self.meshes = 0
        self.solids: dict[tuple[int, str], SolidRef] = {}
        self.joint_links: dict[tuple[int, str], tuple[int, int]] = {}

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
        for ob in self.scene.obstacles:
            if not ob.shape.has_volume:
                continue  # nothing to draw or to collide with (the loader warned)
            part = _Part(ob.shape, Pose3D(), ob.look)
            body = pb.createMultiBody(
                0,
                self.collision([part]),
                self.visual([part]),
                basePosition=ob.pose.position,
                baseOrientation=ob.pose.quaternion,
                physicsClientId=c,
            )
            self.apply_textures(body, -1, [part])
            obstacles[ob.name] = body
            static.append(body)
        for t in self.scene.tracks:
            self.track(t)
        robots = tuple(
            tuple(self.robot(i, robot)) if robot.solids else ()
            for i, robot in enumerate(self.scene.robots)
        )
        for thing in self.scene.things:
            self.free_solid(-1, thing)
        return SceneBodies(tuple(static), obstacles, robots, self.solids, self.joint_links)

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

    def visual(self, parts: list[_Part]) -> int:
        if not parts:
            return -1
        kwargs: dict[str, list] = {
            "shapeTypes": [], "halfExtents": [], "radii": [], "lengths": [], "fileNames": [],
            "meshScales": [], "rgbaColors": [], "visualFramePositions": [],
            "visualFrameOrientations": [],
        }  # fmt: skip
        for part in parts:
            textured = self.texture_id(part.look.texture) is not None
            mesh = textured and part.shape.kind == "cuboid"
            kwargs["shapeTypes"].append(pb.GEOM_MESH if mesh else _GEOMS[part.shape.kind])
            sx, sy, sz = part.shape.size
            kwargs["halfExtents"].append([sx / 2, sy / 2, sz / 2])
            kwargs["radii"].append(part.shape.radius)
            kwargs["lengths"].append(sz)
            kwargs["fileNames"].append(self.mesh_file(part) if mesh else "")
            kwargs["meshScales"].append([1.0, 1.0, 1.0])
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

    def solid_parts(self, robot: Robot | None, solid: Solid) -> list[_Part]:
        """The solid's shape, its shells and the joint markers SimTwo draws on it."""
        parts = [_Part(solid.shape, Pose3D(position=solid.shape_offset), solid.look)]
        if robot is not None:
            parts += [_Part(s.shape, s.pose, s.look) for s in robot.shells if s.body == solid.name]
            parts += _joint_markers(robot, solid)
        return [p for p in parts if p.shape.has_volume]  # the loader warned about the others

    def free_solid(self, robot_index: int, solid: Solid) -> int:
        robot = self.scene.robots[robot_index] if robot_index >= 0 else None
        parts = self.solid_parts(robot, solid)
        body = pb.createMultiBody(
            _body_mass(robot, solid),
            self.collision(parts),
            self.visual(parts),
            basePosition=solid.pose.position,
            baseOrientation=solid.pose.quaternion,
            physicsClientId=self.client,
        )
        self.apply_textures(body, -1, parts)
        if robot_index >= 0:
            self.solids[(robot_index, solid.name)] = SolidRef(body, -1, Pose3D())
        return body

    def robot(self, index: int, robot: Robot) -> list[int]:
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
            offset = compose(inverse(frame), solid.pose)  # the solid's frame in the link frame
            parts = [
                _Part(p.shape, compose(offset, p.frame), p.look)
                for p in self.solid_parts(robot, solid)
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
        base_parts = self.solid_parts(robot, root)
        body = pb.createMultiBody(
            _body_mass(robot, root),
            self.collision(base_parts),
            self.visual(base_parts),
            basePosition=root.pose.position,
            baseOrientation=root.pose.quaternion,
            physicsClientId=self.client,
            **fields,
        )
        self.apply_textures(body, -1, base_parts)
        for link, parts in enumerate(link_parts):
            self.apply_textures(body, link, parts)
        self.solids[(index, root.name)] = SolidRef(body, -1, Pose3D())
        for link, (_, joint) in enumerate(tree):
            self.joint_links[(index, joint.name)] = (body, link)
        # The links were recorded before their multibody existed: give them its id.
        for (ri, name), ref in list(self.solids.items()):
            if ri == index and ref.body == -1:
                self.solids[(ri, name)] = SolidRef(body, ref.link, ref.offset)
        return body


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
