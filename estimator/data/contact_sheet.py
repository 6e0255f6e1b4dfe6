"""A contact sheet of a collected dataset: sample images beside a top-view map of its spots.

`simtwo-bridge dataset show DIR --out sheet.png` writes one PNG: a grid of randomly drawn
images, each labelled with its pose (x, y in mm, θ in degrees, world frame) and the number of
ArUco markers decoded in it, and a map of the field seen from above (world x to the right,
y up, metres) with the obstacles, the markers and every sampled spot coloured by how many
markers its images decode on average. It is meant for a quick look at what a dataset covers
and where the camera sees too little.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PathCollection
from matplotlib.figure import Figure, SubFigure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon, Rectangle

import scenes
from estimator.data.dataset import Dataset, DatasetError, DatasetInfo, Row, open_dataset
from estimator.data.freespace import FreeSpace, free_space
from estimator.data.images import load_image

_DPI = 100
_CELL_IN = (1.9, 1.75)  # inches per sample image, its two-line title included
_MAP_IN = 8.5  # inches of the map's width, colorbar included
_AXES_IN, _AXES_RATIO = 6.5, 1.3  # the map axes' box, roughly: width (in), width/height
_FLOOR_NZ = 0.9  # a marker whose normal has z above this lies on the floor
_AMBIGUOUS = "tab:red"


@dataclass(frozen=True)
class Spot:
    """One sampled position (x, y in m, world frame) and what its images decoded.

    images: how many images were taken there; mean_markers: markers decoded per image,
    averaged over them; all_ambiguous: every one of them is flagged ambiguous.
    """

    x: float
    y: float
    images: int
    mean_markers: float
    all_ambiguous: bool


@dataclass(frozen=True)
class _SceneMap:
    """What the map draws from the scene: free space (None when the scene is unavailable),
    the names of the other robots (the parts), the markers and a note for the title."""

    space: FreeSpace | None
    others: frozenset[str]
    markers: tuple[scenes.Marker, ...]
    note: str


def spot_summary(rows: tuple[Row, ...] | list[Row]) -> list[Spot]:
    """The unique (x, y) of `rows`, in order of first appearance, with their marker means.

    Rows at one spot differ only in heading; they are grouped by their exact coordinates,
    which the sampler writes rounded to the nanometre, so equal spots compare equal.
    """
    groups: dict[tuple[float, float], list[Row]] = {}
    for row in rows:
        groups.setdefault((row.x, row.y), []).append(row)
    return [
        Spot(
            x=x,
            y=y,
            images=len(group),
            mean_markers=sum(len(r.markers) for r in group) / len(group),
            all_ambiguous=all(r.ambiguous for r in group),
        )
        for (x, y), group in groups.items()
    ]


def pick_rows(rows: tuple[Row, ...] | list[Row], samples: int, seed: int) -> list[Row]:
    """`samples` rows drawn without replacement by a numpy Generator seeded with `seed`,
    in manifest order (all rows when there are no more than `samples`)."""
    if samples < 1:
        raise ValueError(f"samples {samples}: expected at least 1 image on the sheet")
    if len(rows) <= samples:
        return list(rows)
    chosen = np.random.default_rng(seed).choice(len(rows), size=samples, replace=False)
    return [rows[i] for i in sorted(chosen.tolist())]


def row_label(row: Row) -> str:
    """The two-line title of a sample image: pose (mm, degrees) and markers decoded."""
    n = len(row.markers)
    return (
        f"x {row.x * 1000:.0f}  y {row.y * 1000:.0f} mm\n"
        f"θ {math.degrees(row.theta):.0f}°  {n} marker{'' if n == 1 else 's'}"
    )


def contact_sheet(
    dataset: str | Path, out: str | Path, *, samples: int = 24, seed: int = 0
) -> Path:
    """Write the contact sheet of the dataset directory `dataset` to the PNG `out`.

    samples: how many images to show (all of them when the dataset has fewer), drawn with
    a numpy Generator seeded with `seed`, so the same arguments give the same sheet.
    Poses on the sheet are SimTwo world poses: x, y labelled in mm, θ in degrees
    (counter-clockwise from world +x); the map is in metres, world x to the right, y up.
    The folder of `out` is created when missing. Returns `out` as a Path.

    Raises ValueError when samples < 1, DatasetError when `dataset` is not a complete
    dataset or one of the drawn images cannot be read.
    """
    if samples < 1:  # checked before the dataset is read: the cheaper mistake first
        raise ValueError(f"samples {samples}: expected at least 1 image on the sheet")
    data = open_dataset(dataset)
    if not data.rows:
        raise DatasetError(f"{data.folder}: the dataset has no images to show")
    picked = pick_rows(data.rows, samples, seed)
    cols, grid_rows = _grid_shape(len(picked), _aspect(data.info))
    width = cols * _CELL_IN[0] + _MAP_IN
    height = max(grid_rows * _CELL_IN[1], 0.75 * _MAP_IN) + 0.9
    # A bare Figure with its own Agg canvas: nothing registers with pyplot, so no window
    # can open and nothing is left to close once the figure goes out of scope.
    fig = Figure(figsize=(width, height), dpi=_DPI, layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subfigures(1, 2, width_ratios=[cols * _CELL_IN[0], _MAP_IN], wspace=0.02)
    spare = height - 0.9 - grid_rows * _CELL_IN[1]
    if spare > 0.1:  # a short grid stays at the top instead of spreading over the map's height
        left = left.subfigures(2, 1, height_ratios=[grid_rows * _CELL_IN[1], spare])[0]
    _draw_samples(left, data.folder, picked, cols, grid_rows)
    _draw_map(right, data, _scene_map(data.info))
    fig.suptitle(_headline(data), fontsize=13)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    return out


def _aspect(info: DatasetInfo) -> float:
    """Width / height of the stored images."""
    w, h = info.size
    return w / h if h > 0 else 4 / 3


def _grid_shape(n: int, aspect: float) -> tuple[int, int]:
    """Columns and rows for n images: a roughly square block of wide cells."""
    cols = max(1, min(n, math.ceil(math.sqrt(n * aspect))))
    return cols, math.ceil(n / cols)


def _headline(data: Dataset) -> str:
    """The suptitle: folder, images, ambiguous share and image size."""
    n = len(data.rows)
    ambiguous = sum(r.ambiguous for r in data.rows)
    share = 100 * ambiguous / n if n else 0.0
    size = f"{data.info.size[0]}×{data.info.size[1]} px"
    return (
        f"{data.folder.resolve().name}: {n} images, {ambiguous} ambiguous ({share:.1f} %), {size}"
    )


def _draw_samples(sub: SubFigure, folder: Path, rows: list[Row], cols: int, grid_rows: int) -> None:
    """The grid of sample images, each titled with its label; ambiguous ones framed red."""
    axes = sub.subplots(grid_rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, row in zip(axes.flat, rows, strict=False):
        ax.set_axis_on()
        ax.imshow(load_image(folder / row.file), interpolation="nearest")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(row_label(row), fontsize=8)
        if row.ambiguous:
            ax.set_xlabel("ambiguous", color=_AMBIGUOUS, fontsize=8, labelpad=1)
            for spine in ax.spines.values():
                spine.set_edgecolor(_AMBIGUOUS)
                spine.set_linewidth(2)


def draw_top_view(ax: Axes, scene: scenes.Scene) -> None:
    """The scene from above on `ax`: the field outline, obstacles and other robots in grey,
    floor markers as hollow squares, wall markers as triangles; world metres."""
    robot = scene.camera.robot if scene.camera else 0
    others = frozenset(r.name for i, r in enumerate(scene.robots) if i != robot)
    _draw_floor(ax, _SceneMap(free_space(scene, robot), others, scene.markers, ""))
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")


def _scene_map(info: DatasetInfo) -> _SceneMap:
    """The scene of the dataset, for the map; without it (moved or deleted) only the spots
    can be drawn, which is still worth a sheet, so failures become a note, not an error."""
    path = info.scene_path
    try:
        scene = scenes.load(path) if path else None
    except (scenes.SceneError, OSError) as e:
        return _SceneMap(None, frozenset(), (), f"scene not drawn: {e}")
    if scene is None or scene.camera is None:
        return _SceneMap(None, frozenset(), (), "scene not drawn: no scene with a camera")
    robot = scene.camera.robot
    others = frozenset(r.name for i, r in enumerate(scene.robots) if i != robot)
    note = "" if info.scene_hash == scene.content_hash else "scene changed since collection"
    return _SceneMap(free_space(scene, robot), others, scene.markers, note)


def _draw_map(sub: SubFigure, data: Dataset, scene: _SceneMap) -> None:
    """The top view: field, obstacles, markers and the spots coloured by markers decoded."""
    ax = sub.subplots()
    if scene.space is not None:
        _draw_floor(ax, scene)
    _draw_region(ax, data.info)
    spots = spot_summary(data.rows)
    points = _draw_spots(ax, spots, data.info)
    bar = sub.colorbar(points, ax=ax, shrink=0.8, pad=0.01)
    bar.set_label("mean markers decoded per image at the spot")
    ax.set_aspect("equal")
    ax.set_xlabel("world x (m)")
    ax.set_ylabel("world y (m)")
    ax.grid(True, linewidth=0.3, alpha=0.5)
    title = f"{len(spots)} spots{_sampling_text(data.info)}"
    if scene.note:
        title += f" ({scene.note})"
    ax.set_title(title, fontsize=10)
    ax.legend(
        handles=_legend_handles(scene),
        loc="upper left",
        bbox_to_anchor=(0, -0.08),
        ncol=4,
        fontsize=8,
        frameon=False,
    )


def _sampling_text(info: DatasetInfo) -> str:
    """How the spots were sampled, for the map's title ("" when dataset.json does not say)."""
    sampling = info.sampling or {}
    if sampling.get("random"):
        return f", {sampling['random']} random poses"
    if sampling.get("grid"):
        turns = sampling.get("rotations", "?")
        return f", grid {sampling['grid'] * 1000:g} mm × {turns} heading{'' if turns == 1 else 's'}"
    return ""


def _draw_floor(ax: Axes, scene: _SceneMap) -> None:
    """Field outline, obstacles and other robots (parts) filled grey, markers as small
    symbols: hollow squares on the floor, triangles on walls."""
    space = scene.space
    assert space is not None
    if space.field is not None:
        ax.add_patch(Polygon(space.field, closed=True, fill=False, edgecolor="black", lw=1.2))
    for name, poly in space.blocks:
        # Other robots (the parts) get a darker grey so they stand out from the walls.
        shade = "dimgrey" if name in scene.others else "silver"
        ax.add_patch(Polygon(poly, closed=True, facecolor=shade, edgecolor="grey", lw=0.5))
    floor = [m for m in scene.markers if m.normal[2] > _FLOOR_NZ]
    wall = [m for m in scene.markers if m.normal[2] <= _FLOOR_NZ]
    # Floor markers hollow and black, so they cannot be taken for the coloured spots.
    if floor:
        xy = np.array([m.center[:2] for m in floor])
        ax.scatter(
            xy[:, 0],
            xy[:, 1],
            s=16,
            marker="s",
            facecolors="none",
            edgecolors="black",
            linewidths=0.8,
            zorder=3,
        )
    if wall:
        xy = np.array([m.center[:2] for m in wall])
        ax.scatter(xy[:, 0], xy[:, 1], s=16, marker="^", color="tab:orange", zorder=3)
    x0, y0, x1, y1 = space.bounds
    margin = 0.04 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - margin, x1 + margin)
    ax.set_ylim(y0 - margin, y1 + margin)


def _draw_region(ax: Axes, info: DatasetInfo) -> None:
    """The sampling region of dataset.json as a dashed rectangle."""
    region = (info.sampling or {}).get("region")
    if region and len(region) == 4:
        x0, y0, x1, y1 = (float(v) for v in region)
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                fill=False,
                linestyle="--",
                edgecolor="tab:green",
                lw=1,
                zorder=2,
            )
        )


def _draw_spots(ax: Axes, spots: list[Spot], info: DatasetInfo) -> PathCollection:
    """Spots as points coloured by their mean; all-ambiguous ones crossed in red.

    Returns the scatter, for the colorbar.
    """
    xy = np.array([(s.x, s.y) for s in spots], dtype=float).reshape(-1, 2)
    means = np.array([s.mean_markers for s in spots], dtype=float)
    size = _spot_size(ax, spots, info)
    points = ax.scatter(
        xy[:, 0],
        xy[:, 1],
        c=means,
        s=size,
        cmap="viridis",
        vmin=0,
        vmax=max(1.0, float(means.max(initial=0.0))),
        edgecolors="none",
        zorder=4,
    )
    bad = np.array([s.all_ambiguous for s in spots], dtype=bool)
    if bad.any():
        ax.scatter(
            xy[bad, 0],
            xy[bad, 1],
            s=size * 1.6,
            marker="x",
            color=_AMBIGUOUS,
            linewidths=1.0,
            zorder=5,
        )
    return points


def _spot_size(ax: Axes, spots: list[Spot], info: DatasetInfo) -> float:
    """Scatter area (pt²) so neighbouring grid spots nearly touch on the map, within limits."""
    grid = float((info.sampling or {}).get("grid") or 0.0)
    if grid <= 0:  # random poses: no spacing to match, so shrink with the count instead
        return float(np.clip(4000 / max(len(spots), 1), 6, 40))
    if ax.get_autoscale_on():  # no field drawn: the map will span the spots themselves
        xs, ys = [s.x for s in spots], [s.y for s in spots]
        span_x, span_y = max(xs) - min(xs) + 2 * grid, max(ys) - min(ys) + 2 * grid
    else:
        span_x, span_y = np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim())
    # The axes box is about _AXES_IN wide and 1/_AXES_RATIO as tall; with an equal aspect
    # the longer span (relative to the box) sets the scale in points per metre.
    points_per_m = _AXES_IN * 72 / max(span_x, span_y * _AXES_RATIO)
    return float(np.clip((0.8 * grid * points_per_m) ** 2, 6, 60))


def _legend_handles(scene: _SceneMap) -> list[Any]:
    """Legend entries for what the map draws."""
    handles: list[Any] = [
        Line2D([], [], marker="o", linestyle="", color="tab:cyan", label="sampled spot"),
        Line2D([], [], marker="x", linestyle="", color=_AMBIGUOUS, label="all images ambiguous"),
        Patch(fill=False, edgecolor="tab:green", linestyle="--", label="sampling region"),
    ]
    if scene.space is not None:
        handles += [
            Patch(fill=False, edgecolor="black", label="field"),
            Patch(facecolor="silver", edgecolor="grey", label="obstacle"),
            Patch(facecolor="dimgrey", edgecolor="grey", label="other robot / part"),
            Line2D(
                [],
                [],
                marker="s",
                linestyle="",
                markerfacecolor="none",
                markeredgecolor="black",
                label="floor marker",
            ),
            Line2D([], [], marker="^", linestyle="", color="tab:orange", label="wall marker"),
        ]
    return handles
