"""SimTwo's sensors, measured in the PyBullet world (spec §2.6).

Sources: ``ODERobots.pas`` (``TSensor.PreProcess``, ``UpdateMeasures``, ``NoiseModel``,
``PostProcess``, ``InsideGLPolygonsTaged``) and ``Viewer.pas`` (``LoadSensorsFromXML`` lays
out the rays, ``nearCallback`` keeps each ray's nearest contact, the physics loop orders it).

As in SimTwo, a ray's measurement is its nearest contact within ``beam length`` m: distance
(m), world point and the solid hit (a robot's solid or shell, an obstacle, a thing, the
invisible floor plane z = 0 or walls at x, y = ±12 m); ODE never collides geoms of one body,
so a ray misses its own body and that body's shells. After each 1 ms step each sensor's clock
advances by dt and, once past its ``period``, loses one period and measures (then its noise
model runs); scripts read the last measurement. ``GetSensorVal`` gives −1 while measure 0 is
flagged "no measure".

Small differences: SimTwo casts the rays before the step that ends a period, this engine
after it; the sim calls its script at t = 0 (SimTwo after ~41 ms of measuring), so the engine
also measures once when it starts; a ray starting inside another body misses it (ODE reports
where it leaves); ranger2d rays are cast together (SimTwo sweeps them over the period); the
solenoid's pull adds to a body's forces (SimTwo's ``dBodySetForce`` replaces them).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from scenes import World
from scenes._pybullet import pb
from scenes.model import RGBA, Pose3D, Sensor, Shape
from scenes.placement import placed
from scenes.transforms import compose, inverse, pose_from, rot_y, rot_z, rotation, transform_point
from sim.physics import Physics

WORLD_HALF = 12.0  # m: SimTwo's invisible walls at x, y = ±12
ONE_RAY = frozenset({"IRSharp", "capacitive", "inductive", "pentip", "solenoid", "RFID"})
_MAX_HITS = 16  # hits asked for per ray, at most
_BATCH = 8192  # rays per rayTestBatch call


@dataclass(frozen=True, slots=True)
class HitObject:
    """What a ray hit, as SimTwo's ``TSolid`` tells a sensor: its ID, its matter flags
    (``metallic``, ``ferromagnetic``, ``rfidtag``), whether it has a canvas, whether it is
    the floor plane, and the PyBullet (body, link) a solenoid pulls (None: static)."""

    name: str
    flags: frozenset[str] = frozenset()
    canvas: bool = False
    floor: bool = False
    body: tuple[int, int] | None = None


FLOOR = HitObject("", floor=True)
WALL = HitObject("")
UNKNOWN = HitObject("")  # a PyBullet body the scene model does not describe
# SimTwo's invisible planes: normal, offset (n·p = offset), what a ray hitting them reports.
_X, _Y = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
_PLANES = (((0.0, 0.0, 1.0), 0.0, FLOOR), (_X, -WORLD_HALF, WALL), (_X, WORLD_HALF, WALL),
           (_Y, -WORLD_HALF, WALL), (_Y, WORLD_HALF, WALL))  # fmt: skip


@dataclass(frozen=True, slots=True)
class _Part:
    """One geom of a PyBullet link: what it is, its shape and its frame in the solid's."""

    what: HitObject
    shape: Shape
    frame: Pose3D


@dataclass(frozen=True, slots=True)
class _Link:
    """A PyBullet link's geoms; robot and solid name give its pose (robot −1: none needed)."""

    robot: int
    solid: str
    parts: tuple[_Part, ...]


@dataclass(slots=True)
class RayHits:
    """Each ray's nearest contact: hit, distance m (−1: none), world point m, and the
    PyBullet (body, link) hit or else the invisible plane (`Sensors.hit_object` tells it)."""

    hit: np.ndarray
    dist: np.ndarray
    pos: np.ndarray
    keys: list[tuple[int, int] | None]
    planes: list[HitObject | None]


@dataclass(eq=False)
class SensorState:
    """One sensor as SimTwo keeps it. origins, directions: its rays in its parent frame (the
    robot solid's, `parent` being its PyBullet (body, link); the world's for a world sensor);
    values: its measures (``GetSensorValues``); has_measure: measure 0's flag; vin: the
    solenoid drive (``SetSensorVin``); color: RGBA in [0, 1] (``SetSensorColor``, kept:
    the world draws no beams); elapsed: s since its last refresh."""

    model: Sensor
    robot: int | None
    parent: tuple[int, int] | None
    origins: np.ndarray
    directions: np.ndarray
    values: np.ndarray
    has_measure: bool = False
    vin: float = 0.0
    color: RGBA = (0.5, 0.5, 0.5, 1.0)
    elapsed: float = 0.0
    tags: frozenset[str] = field(default_factory=frozenset)


def ray_layout(sensor: Sensor) -> tuple[np.ndarray, np.ndarray]:
    """(origins (n, 3) m, unit directions (n, 3)) of a sensor's rays in its parent frame, as
    ``LoadSensorsFromXML`` creates them.

    One ray for IRSharp, capacitive, inductive, pentip, solenoid and RFID. floorline: a
    √rays × √rays grid (rounded) spaced final_width/2 along the *parent's* x (rows, inner)
    and y (columns), parallel. ranger2d: max(3, rays) rays fanned from −angle/2 to +angle/2
    in the plane of Rx·Ry (about z before SimTwo's Ry(90°)). None for IR and beacon (no
    ray), imu (its ray never collides) and spraygun (no ray sensor in the sources read).
    """
    r = rotation(sensor.pose)
    p = np.asarray(sensor.pose.position, dtype=float)
    beam = sensor.beam
    if sensor.kind in ONE_RAY:
        return p[None, :], r[:, 2][None, :]
    if sensor.kind == "floorline":
        side = round(math.sqrt(max(beam.rays, 0)))
        step, mid = beam.final_width / 2, (side - 1) / 2
        offsets = [((row - mid) * step, (col - mid) * step, 0.0)
                   for col in range(side) for row in range(side)]  # fmt: skip
        origins = p + np.array(offsets, dtype=float).reshape(-1, 3)
        return origins, np.tile(r[:, 2], (len(origins), 1))
    if sensor.kind == "ranger2d":
        n = max(3, beam.rays)
        mid = (n - 1) / 2
        fan = r @ rot_y(math.pi / 2).T  # Rx·Ry·Rz: the frame the fan turns in
        deltas = [0.5 * beam.angle * (i - mid) / mid for i in range(n)]
        dirs = np.array([fan @ (math.cos(d), math.sin(d), 0.0) for d in deltas])
        return np.tile(p, (n, 1)), dirs
    return np.zeros((0, 3)), np.zeros((0, 3))


def solenoid_force(vin: float, fmax: float, k2: float, dist: float) -> float:
    """The solenoid's pull (N) on what its ray hits at `dist` m: 0.5·Vin·fmax/(1 + k2·d)²,
    with d = max(0, dist) (``TSensor.PostProcess``)."""
    return 0.5 * vin * fmax / (1.0 + max(0.0, dist) * k2) ** 2


def str_to_int(text: str) -> int:
    """Pascal's ``StrToIntDef(text, 0)``: a decimal or $/0x hexadecimal 32-bit integer with an
    optional sign, else 0 (an RFID tag's value is its solid's ID read this way)."""
    m = re.fullmatch(r"\s*([+-]?)(?:(\d+)|(?:\$|0[xX])([0-9a-fA-F]+))", text)
    if m is None:
        return 0
    value = int(m.group(2), 10) if m.group(2) else int(m.group(3), 16)
    value = -value if m.group(1) == "-" else value
    return value if -(2**31) <= value < 2**31 else 0


def polygon_edges(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The edges (xi, yi, xj, yj) of polygons (k, 2) as an (E, 4) array, j the previous
    vertex, and which polygon each belongs to as an (E, P) 0/1 matrix."""
    edges = [np.hstack([p, np.roll(p, 1, axis=0)]) for p in polygons]
    owner = np.repeat(np.arange(len(polygons)), [len(p) for p in polygons])
    return np.vstack(edges or [np.zeros((0, 4))]), np.eye(len(polygons))[owner]


def inside_polygons(
    points: np.ndarray, polygons: list[np.ndarray], edges: tuple | None = None
) -> np.ndarray:
    """Whether each xy point (n, 2) lies in any polygon (k, 2), by SimTwo's even-odd rule: an
    edge counts when yi <= y < yj (or the reverse) and x is left of its crossing. edges:
    `polygon_edges(polygons)`, when already known."""
    lines, owner = edges if edges is not None else polygon_edges(polygons)
    x, y = points[:, :1], points[:, 1:2]
    xi, yi, xj, yj = lines.T
    spans = ((yi <= y) & (y < yj)) | ((yj <= y) & (y < yi))  # never true when yi = yj
    with np.errstate(divide="ignore", invalid="ignore"):
        crossed = spans & (x < (xj - xi) * (y - yi) / (yj - yi) + xi)
    return ((crossed.astype(float) @ owner) % 2 == 1).any(axis=1)


def apply_noise(state: SensorState, rng: np.random.Generator) -> None:
    """SimTwo's ``TSensor.NoiseModel``, when the XML has ``<noise>``.

    IRSharp (with a measure): the IR voltage model iv = gain·d + offset gives the distance a
    Gaussian error of variance (var_d·d + var_k)/(gain/iv²)². Every other kind, every measure:
    value ← gain·value + offset + N(0, stdev) + N(0, value·stdev_p).
    """
    noise = state.model.noise
    if not noise:
        return
    v = state.values
    if state.model.kind == "IRSharp":
        iv = noise["gain"] * v[0] + noise["offset"]
        if not state.has_measure or iv == 0:
            return
        m = -noise["gain"] / iv**2
        var = (noise["var_d"] * v[0] + noise["var_k"]) / m**2 if m != 0 else 0.0
        if var > 0:  # SimTwo takes sqrt of a negative variance; no noise is the sane reading
            v[0] += rng.normal(0.0, math.sqrt(var))
        return
    extra = np.full(len(v), noise["offset"])
    if noise["stdev"] != 0:
        extra += rng.normal(0.0, abs(noise["stdev"]), len(v))
    if noise["stdev_p"] != 0:
        extra += rng.normal(0.0, np.abs(v * noise["stdev_p"]))
    v[:] = noise["gain"] * v + extra


def _surface_distance(part: _Part, point: np.ndarray) -> float:
    """|signed distance| (m) of a point in the solid's frame to a part's surface."""
    q = rotation(part.frame).T @ (point - np.asarray(part.frame.position))
    half = np.asarray(part.shape.size, dtype=float) / 2
    if part.shape.kind == "sphere":
        return abs(float(np.linalg.norm(q)) - half[0])
    if part.shape.kind == "cylinder":
        d = np.array([math.hypot(q[0], q[1]) - half[0], abs(q[2]) - half[2]])
    else:
        d = np.abs(q) - half
    return abs(float(np.linalg.norm(np.maximum(d, 0.0)) + min(float(d.max()), 0.0)))


def _links(world: World) -> dict[tuple[int, int], _Link]:
    """Every PyBullet link a ray can hit, with the geoms SimTwo would tell apart."""
    scene = world.scene
    out: dict[tuple[int, int], _Link] = {}
    for r, robot in enumerate(scene.robots):
        for solid in robot.solids:
            try:
                key = world.solid_link(r, solid.name)
            except KeyError:
                continue
            own = HitObject(solid.name, solid.flags, solid.canvas is not None, body=key)
            parts = [_Part(own, solid.shape, Pose3D(position=solid.shape_offset))]
            parts += [_Part(HitObject(s.name, s.flags, body=key), s.shape, s.pose)
                      for s in robot.shells if s.body == solid.name]  # fmt: skip
            parts = [p for p in parts if p.shape.has_volume]  # as scenes.build does
            if parts:
                out[key] = _Link(r, solid.name, tuple(parts))
    for ob in scene.obstacles:
        try:
            body = world.obstacle_body(ob.name)
        except KeyError:
            continue  # no volume: not in the world
        what = HitObject(ob.name, canvas=ob.canvas is not None)
        out[(body, -1)] = _Link(-1, "", (_Part(what, ob.shape, Pose3D()),))
    out.update(_thing_links(world))
    return out


def _thing_links(world: World) -> dict[tuple[int, int], _Link]:
    """The things' links as they are now: scene things, and those scripts added or rebuilt
    (SetThingSize, MeshThing), with the flags of what each is."""
    out: dict[tuple[int, int], _Link] = {}
    for i in range(world.thing_count()):
        thing, key = world.thing_model(i), (world.thing_body(i), -1)
        what = HitObject(thing.name, thing.flags, thing.canvas is not None, body=key)
        out[key] = _Link(-1, "", (_Part(what, thing.shape, Pose3D()),))
    return out


class Sensors:
    """Every sensor of a world under `physics`, measured as SimTwo measures them.

    robots[R][i]: sensor i of robot R (robot-file order); all: SimTwo's global list, which
    holds every sensor in load order — each robot's, then the scene's sensor files (the order
    of every SimTwo scene at hand, whose ``<sensors>`` come after their robots). Registers a
    refresh after each physics step and the solenoids' pull before each. seed: the noise's.
    """

    def __init__(self, physics: Physics, seed: int = 0) -> None:
        self.physics = physics
        self.world = physics.world
        self.client = physics.client
        self.rng = np.random.default_rng(seed)
        scene = self.world.scene
        self.robots = [[self._state(s, r) for s in robot.sensors]
                       for r, robot in enumerate(scene.robots)]  # fmt: skip
        self.all = [s for sensors in self.robots for s in sensors]
        self.all += [self._state(s, None) for s in scene.sensors]
        self._solenoids = [s for s in self.all if s.model.kind == "solenoid" and len(s.origins)]
        self._links = _links(self.world)
        self._statics = self._static_bodies()
        self._revision = self.world.revision
        self._floor = self.world.static_bodies()[0]
        # SimTwo tells a track polygon by its GL hint: the last <tag> of its element.
        self._polygons = [(t.tags[-1] if t.tags else "", np.asarray(p, dtype=float))
                          for t in scene.tracks for p in t.polygons if len(p) >= 3]  # fmt: skip
        self._edges: dict[frozenset[str], tuple[np.ndarray, np.ndarray]] = {}
        self.measure(self.all)
        physics.after_step.append(self._tick)
        physics.before_step.append(self._pull)

    def _state(self, sensor: Sensor, robot: int | None) -> SensorState:
        origins, dirs = ray_layout(sensor)
        parent = None
        if robot is not None and sensor.body is not None:
            try:
                parent = self.world.solid_link(robot, sensor.body)
            except KeyError:
                origins, dirs = np.zeros((0, 3)), np.zeros((0, 3))  # nowhere to measure from
            if sensor.absolute_coords and parent is not None:
                origins, dirs = self._from_file_frame(robot, sensor.body, origins, dirs)
        count = max(sensor.beam.rays, 0) if sensor.kind == "ranger2d" else 1  # its values
        tags = frozenset(t for t in sensor.tags if t)
        return SensorState(sensor, robot, parent, origins, dirs, np.zeros(count),
                           color=sensor.color, tags=tags)  # fmt: skip

    def _static_bodies(self) -> frozenset[int]:
        w = self.world
        things = frozenset(w.thing_body(i) for i in range(w.thing_count()))
        return things | frozenset(w.static_bodies()[1:])

    def _forget_removed(self) -> None:
        """Follow the things and obstacles a script added, rebuilt or deleted: PyBullet may
        reuse a removed body's id, and a rebuilt thing keeps its flags under its new body (an
        obstacle a script adds has none)."""
        if self.world.revision == self._revision:
            return  # nothing added, rebuilt or deleted since the last look
        self._revision = self.world.revision
        now = self._static_bodies()
        for body in self._statics - now:
            self._links.pop((body, -1), None)
        self._statics = now
        self._links.update(_thing_links(self.world))

    def _from_file_frame(
        self, robot: int, body: str, origins: np.ndarray, dirs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Rays given in the robot file's frame (``absolute_coords``) in the body's frame:
        SimTwo fixes them to the body where it stands in the file, before placing it."""
        model = self.world.scene.robots[robot]
        turn = rot_z(model.placement_yaw)
        # The file's frame placed as the robot's solids are: its origin goes where
        # `scenes.placement.placed` takes it, its axes turned with them.
        origin = placed(np.zeros(3), np.asarray(model.origin), turn, np.asarray(model.placement))
        placing = pose_from(turn, origin)
        rel = compose(inverse(model.solid(body).pose), placing)
        r, p = rotation(rel), np.asarray(rel.position)
        return origins @ r.T + p, dirs @ r.T

    def _world_rays(
        self, sensors: list[SensorState]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int] | None]]:
        """World origins, directions, lengths and the (body, link) each ray must skip."""
        self._forget_removed()
        poses: dict[tuple[int, str], tuple[np.ndarray, np.ndarray]] = {}
        origins, dirs, lengths, skip = [], [], [], []
        for s in sensors:
            o, d = s.origins, s.directions
            if s.parent is not None:  # rays fixed to a robot solid
                key = (s.robot, s.model.body)
                if key not in poses:
                    pose = self.world.solid_pose(*key)
                    poses[key] = (rotation(pose), np.asarray(pose.position))
                r, p = poses[key]
                o, d = o @ r.T + p, d @ r.T
            origins.append(o)
            dirs.append(d)
            lengths.append(np.full(len(o), s.model.beam.length))
            skip += [s.parent] * len(o)
        return np.concatenate(origins), np.concatenate(dirs), np.concatenate(lengths), skip

    def cast(self, origins: np.ndarray, dirs: np.ndarray, lengths: np.ndarray,
             skip: list[tuple[int, int] | None]) -> RayHits:  # fmt: skip
        """Each ray's nearest contact within its length, skipping its own (body, link).

        PyBullet's nearest hit may be the ray's own body (even at fraction 0, from inside near
        a face): such rays then ask for every hit, k-th after k-th, and keep the nearest."""
        n = len(origins)
        starts, ends = origins.tolist(), (origins + dirs * lengths[:, None]).tolist()
        dist, pos = np.full(n, np.inf), np.zeros((n, 3))
        keys: list[tuple[int, int] | None] = [None] * n
        todo = list(range(n))
        for k in range(-1, _MAX_HITS):  # −1: PyBullet's nearest hit
            results = [res for i in range(0, len(todo), _BATCH) for res in pb.rayTestBatch(
                [starts[j] for j in todo[i : i + _BATCH]], [ends[j] for j in todo[i : i + _BATCH]],
                reportHitNumber=k, physicsClientId=self.client)]  # fmt: skip
            again = []
            for j, (uid, link, fraction, point, _) in zip(todo, results, strict=True):
                own = (uid, link) == skip[j]
                if uid >= 0 and (k >= 0 or own):
                    again.append(j)  # there may be more hits to see
                if uid < 0 or own or uid == self._floor:
                    continue  # nothing, its own body, or the PyBullet floor (SimTwo's is z = 0)
                if fraction * lengths[j] < dist[j]:
                    dist[j], pos[j], keys[j] = fraction * lengths[j], point, (uid, link)
            todo = again
            if not todo:
                break
        hit = np.isfinite(dist)
        planes: list[HitObject | None] = [None] * n
        for normal, offset, plane in _PLANES:
            nd = dirs @ normal
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (offset - origins @ normal) / nd
            closer = (nd != 0) & (t >= 0) & (t <= lengths) & (t < dist)
            dist[closer], hit[closer] = t[closer], True
            pos[closer] = origins[closer] + t[closer, None] * dirs[closer]
            for k in np.flatnonzero(closer):
                keys[k], planes[k] = None, plane
        return RayHits(hit, np.where(hit, dist, -1.0), pos, keys, planes)

    def hit_object(self, hits: RayHits, k: int) -> HitObject | None:
        """What ray k hit (None: nothing)."""
        key = hits.keys[k]
        return hits.planes[k] if key is None else self._what(key, hits.pos[k])

    def _what(self, key: tuple[int, int], point: np.ndarray) -> HitObject:
        """The geom of a link nearest a hit point: the solid itself or one of its shells."""
        link = self._links.get(key)
        if link is None:
            return UNKNOWN
        if len(link.parts) == 1:
            return link.parts[0].what
        q = transform_point(inverse(self.world.solid_pose(link.robot, link.solid)), point)
        return min(link.parts, key=lambda part: _surface_distance(part, q)).what

    def measure(self, sensors: list[SensorState]) -> None:
        """Refresh `sensors` now (``UpdateMeasures``), then their noise (``NoiseModel``)."""
        rayed = [s for s in sensors if len(s.origins)]
        if rayed:
            hits, first = self.cast(*self._world_rays(rayed)), 0
            for s in rayed:
                self._update(s, hits, slice(first, first + len(s.origins)))
                first += len(s.origins)
        for s in sensors:
            apply_noise(s, self.rng)

    def _update(self, s: SensorState, hits: RayHits, rays: slice) -> None:
        """One sensor's values from its rays' contacts, kind by kind as SimTwo has them."""
        kind = s.model.kind
        hit, dist = hits.hit[rays], hits.dist[rays]
        if kind == "IRSharp":
            s.has_measure = bool(hit[0])
            s.values[0] = dist[0] if hit[0] else 0.0
        elif kind == "capacitive":
            s.has_measure, s.values[0] = True, float(hit[0])
        elif kind in ("inductive", "solenoid", "RFID", "pentip"):
            s.has_measure, value = True, 0.0
            first = self.hit_object(hits, rays.start)  # SimTwo looks at ray 0's solid only
            if first is not None:
                if kind == "RFID" and "rfidtag" in first.flags:
                    value = float(str_to_int(first.name))
                elif kind == "pentip":  # the canvas itself is not painted here
                    value = float(first.canvas)
                else:
                    value = float(("metallic" if kind == "inductive" else "ferromagnetic")
                                  in first.flags)  # fmt: skip
            s.values[0] = value
        elif kind == "floorline":
            s.has_measure, s.values[0] = True, self._floorline(s, hits, rays)
        elif kind == "ranger2d":  # SimTwo never sets a ranger's flag: GetSensorVal is −1
            count = min(len(s.values), len(dist))
            s.values[:count] = dist[:count]

    def _floorline(self, s: SensorState, hits: RayHits, rays: slice) -> float:
        """Fraction of rays whose contact lies in a polygon tagged like the sensor. As in
        SimTwo only if ray 0 hit the floor plane and ray 1 hit something; each ray then counts
        by its own contact's x, y (rays without a contact count as outside)."""
        hit = hits.hit[rays]
        if hits.planes[rays.start] is not FLOOR or (len(hit) > 1 and not hit[1]):
            return 0.0
        if s.tags not in self._edges:
            self._edges[s.tags] = polygon_edges([p for h, p in self._polygons if h in s.tags])
        inside = inside_polygons(hits.pos[rays][:, :2], [], self._edges[s.tags]) & hit
        return float(np.count_nonzero(inside)) / len(hit)

    def _tick(self) -> None:
        """After a physics step: each sensor whose period has passed measures."""
        dt = self.physics.dt
        due = []
        for s in self.all:
            s.elapsed += dt
            if s.elapsed > s.model.period:
                s.elapsed -= s.model.period
                due.append(s)
        if due:
            self.measure(due)

    def _pull(self) -> None:
        """Before a physics step: each driven solenoid (Vin > 0) whose last value is > 0
        pulls what its ray hits now toward the ray's origin, and its body the other way."""
        active = [s for s in self._solenoids if s.vin > 0 and s.values[0] > 0]
        if not active:
            return
        origins, dirs, lengths, skip = self._world_rays(active)
        hits = self.cast(origins, dirs, lengths, skip)
        for k, s in enumerate(active):
            target = self.hit_object(hits, k)
            if not hits.hit[k] or target is None or target.body is None:
                continue
            fmax, _, k2 = s.model.force  # k1 is read by SimTwo but unused
            vec = origins[k] - hits.pos[k]
            d = float(np.linalg.norm(vec))
            vec = vec * (solenoid_force(s.vin, fmax, k2, hits.dist[k]) / d) if d > 0 else vec
            self.physics.forces.add(*target.body, vec)
            if s.parent is not None:
                self.physics.forces.add(*s.parent, -vec)
