"""Which poses a dataset holds: the paper's grids, custom grids, random held-out poses."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from estimator.data.dataset import IMAGES
from estimator.data.freespace import FreeSpace
from scenes.transforms import wrap_angle

DEFAULT_ROTATIONS = 60  # "about 60 photos" per spot, paper §3.3
# Poses of one spec at most: the list is built in memory (about 400 bytes a pose); B4 has
# 612 060 and dataset A 645 480 on the bundled scene.
MAX_POSES = 10_000_000
B_SQUARE = (-0.05, -0.05, 0.05, 0.05)  # the 100 × 100 mm square at the field centre, m
# Preset name: (region or None for the whole field, grid in m). Paper §3.3.
DATASET_PRESETS: dict[str, tuple[tuple[float, float, float, float] | None, float]] = {
    "A": (None, 0.010),
    "B1": (B_SQUARE, 0.010),
    "B2": (B_SQUARE, 0.005),
    "B3": (B_SQUARE, 0.0025),
    "B4": (B_SQUARE, 0.001),
}


@dataclass(frozen=True)
class SamplingSpec:
    """What to collect. Lengths in metres.

    A grid spec covers `region` (x0, y0, x1, y1) with spots every `grid` metres, both ends
    included, and `rotations` headings per spot, 2π·k/rotations for k = 0…rotations−1. A
    random spec (`random` > 0) draws that many poses uniformly over the free part of the
    region and over headings, from `seed`. `shard` = (k, n) keeps every n-th pose from the
    k-th (1-based), so n shards are disjoint and together make the whole set.
    """

    region: tuple[float, float, float, float]
    grid: float = 0.0
    rotations: int = DEFAULT_ROTATIONS
    random: int = 0
    seed: int = 0
    preset: str | None = None
    shard: tuple[int, int] | None = None

    def to_json(self) -> dict:
        """The spec as dataset.json stores it."""
        d = asdict(self)
        d["region"] = list(self.region)
        d["shard"] = list(self.shard) if self.shard else None
        return d

    @classmethod
    def from_json(cls, d: dict) -> SamplingSpec:
        """The spec stored in a dataset.json."""
        return cls(
            region=tuple(d["region"]),
            grid=d["grid"],
            rotations=d["rotations"],
            random=d["random"],
            seed=d["seed"],
            preset=d.get("preset"),
            shard=tuple(d["shard"]) if d.get("shard") else None,
        )

    def names_poses_as(self, other: SamplingSpec) -> bool:
        """Whether a file name stands for the same pose in both specs' datasets. Names are
        grid indices (or draw numbers), so only the region, grid, headings and draws count:
        a shard keeps its whole set's names, and a preset is only a label."""
        fields = ("region", "grid", "rotations", "random", "seed")
        return all(getattr(self, f) == getattr(other, f) for f in fields)

    def shares_poses(self, other: SamplingSpec) -> bool:
        """Whether the two specs' datasets can show one pose under one name: the same names
        (`names_poses_as`) and shards, if any, that share an index. Shard (k, n) keeps the
        indices i ≡ k − 1 (mod n), so two shards meet where k − 1 ≡ k′ − 1 (mod gcd(n, n′))."""
        if not self.names_poses_as(other):
            return False
        (k, n), (k2, n2) = self.shard or (1, 1), other.shard or (1, 1)
        return (k - 1) % math.gcd(n, n2) == (k2 - 1) % math.gcd(n, n2)


def spec_of(d: dict | None, source: str) -> SamplingSpec | None:
    """A ``sampling`` spec as dataset.json or model.json stores it (None when absent, as in
    files from before the field); ValueError naming `source`, where it came from, when it is
    malformed."""
    if d is None:
        return None
    try:
        return SamplingSpec.from_json(d)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{source} is not a readable sampling spec ({e!r})") from e


@dataclass(frozen=True)
class PoseJob:
    """One image to collect: its index in the whole set, file (relative to the dataset
    directory) and the pose (m, rad); ix, iy, k: grid indices and heading index (-1 for
    random poses)."""

    index: int
    file: str
    x: float
    y: float
    theta: float
    ix: int = -1
    iy: int = -1
    k: int = -1


def make_spec(
    space: FreeSpace,
    *,
    preset: str | None = None,
    region: tuple[float, float, float, float] | None = None,
    grid: float | None = None,
    rotations: int = DEFAULT_ROTATIONS,
    random: int = 0,
    seed: int = 0,
    shard: tuple[int, int] | None = None,
) -> SamplingSpec:
    """A checked sampling spec; raises ValueError naming the bad field.

    A preset gives the region and grid (a region or grid given too overrides it); without
    a region the whole field is used.
    """
    if preset is not None:
        if preset not in DATASET_PRESETS:
            raise ValueError(f"unknown preset {preset!r}; choose from {sorted(DATASET_PRESETS)}")
        preset_region, preset_grid = DATASET_PRESETS[preset]
        region = region or preset_region
        grid = grid if grid is not None else preset_grid
    field = space.bounds
    region = tuple(float(v) for v in (region or field))
    x0, y0, x1, y1 = region
    if not (x0 < x1 and y0 < y1):
        raise ValueError(f"--region {x0} {y0} {x1} {y1}: expected X0 < X1 and Y0 < Y1")
    if x1 <= field[0] or x0 >= field[2] or y1 <= field[1] or y0 >= field[3]:
        raise ValueError(
            f"--region {x0} {y0} {x1} {y1} lies outside the field "
            f"(x {field[0]:g}…{field[2]:g}, y {field[1]:g}…{field[3]:g} m)"
        )
    if random < 0:
        raise ValueError(f"--random {random}: expected a positive number of poses")
    if not random:
        if grid is None or not grid > 0 or not math.isfinite(grid):
            raise ValueError(f"--grid {grid}: expected a spacing > 0 m")
        if rotations < 1:
            raise ValueError(f"--rotations {rotations}: expected at least 1")
    if shard is not None:
        k, n = shard
        if not 1 <= k <= n:
            raise ValueError(f"--shard {k}/{n}: expected 1 <= K <= N")
    if random:
        count = random
    else:
        nx = math.floor((x1 - x0) / grid + 1e-9) + 1
        ny = math.floor((y1 - y0) / grid + 1e-9) + 1
        count = nx * ny * rotations
    if count > MAX_POSES:
        raise ValueError(
            f"{count:,} poses asked for, more than {MAX_POSES:,}: choose a coarser --grid, "
            "fewer --rotations or a smaller --region"
        )
    return SamplingSpec(
        region=region,
        grid=0.0 if random else float(grid),
        rotations=1 if random else rotations,
        random=random,
        seed=seed,
        preset=preset,
        shard=shard,
    )


def grid_indices(spec: SamplingSpec) -> tuple[int, int]:
    """Number of grid columns and rows (both ends of the region included)."""
    x0, y0, x1, y1 = spec.region
    # A small tolerance so 0.1 / 0.01 counts 11 spots, not 10.
    nx = math.floor((x1 - x0) / spec.grid + 1e-9) + 1
    ny = math.floor((y1 - y0) / spec.grid + 1e-9) + 1
    return nx, ny


def poses(spec: SamplingSpec, space: FreeSpace) -> list[PoseJob]:
    """Every pose of the spec (only its shard's when it has one), in collection order."""
    jobs = _random_poses(spec, space) if spec.random else _grid_poses(spec, space)
    if spec.shard:
        k, n = spec.shard
        jobs = [j for j in jobs if j.index % n == k - 1]
    return jobs


def _grid_poses(spec: SamplingSpec, space: FreeSpace) -> list[PoseJob]:
    nx, ny = grid_indices(spec)
    x0, y0 = spec.region[:2]
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    ix, iy = ix.ravel(), iy.ravel()
    xs = np.round(x0 + ix * spec.grid, 9)  # exact multiples: no drift along the grid
    ys = np.round(y0 + iy * spec.grid, 9)
    free = space.free(np.column_stack([xs, ys]))
    jobs = []
    digits = max(3, len(str(spec.rotations - 1)))
    for i, j, x, y in zip(ix[free], iy[free], xs[free], ys[free], strict=True):
        for k in range(spec.rotations):
            jobs.append(
                PoseJob(
                    index=len(jobs),
                    file=f"{IMAGES}/y{j:04d}/x{i:04d}_r{k:0{digits}d}.png",
                    x=float(x),
                    y=float(y),
                    theta=wrap_angle(2 * math.pi * k / spec.rotations),
                    ix=int(i),
                    iy=int(j),
                    k=k,
                )
            )
    return jobs


def _random_poses(spec: SamplingSpec, space: FreeSpace) -> list[PoseJob]:
    rng = np.random.default_rng(spec.seed)
    x0, y0, x1, y1 = spec.region
    found: list[tuple[float, float]] = []
    batch = max(4 * spec.random, 1000)
    while len(found) < spec.random:
        xy = np.column_stack([rng.uniform(x0, x1, batch), rng.uniform(y0, y1, batch)])
        free = xy[space.free(xy)]
        if not len(free) and not found:  # not one free point in the first draws
            raise ValueError(f"the region {spec.region} has (almost) no free space for the robot")
        found.extend(map(tuple, free))
    thetas = rng.uniform(-math.pi, math.pi, spec.random)
    return [
        PoseJob(
            index=n,
            file=f"{IMAGES}/random{n // 10000:03d}/r{n:07d}.png",
            x=float(x),
            y=float(y),
            theta=wrap_angle(float(t)),
        )
        for n, ((x, y), t) in enumerate(zip(found[: spec.random], thetas, strict=True))
    ]
