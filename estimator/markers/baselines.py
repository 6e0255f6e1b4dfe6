"""The marker baselines behind the CNN's interface: `predict(rgb)` → Estimate.

- ``analytic`` (the paper's reference [1]): PnP against the scene's known marker corners.
- ``marker-map``: PnP against marker corners learnt from training images (`marker_map`).
- ``forest`` (reference [2]): a random forest on per-marker PnP features (`forest`).

A baseline is kept in a directory like a model: ``baseline.json`` (what it is, the camera, its
mounting, the marker map) and, for the forest, ``forest.skops`` (skops' format, loaded with
only scikit-learn's and NumPy's types trusted: nothing is unpickled). `load_estimator` opens
either kind, or builds the analytic baseline of a scene by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from tqdm import tqdm

from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.images import load_image
from estimator.estimate import Estimate, Estimator, TrainedOn, as_rgb
from estimator.files import file_sha256, read_description, replacing, write_json
from estimator.markers.forest import fit_forest, forest_poses, marker_features
from estimator.markers.marker_map import learn_map
from estimator.markers.pnp import FUSIONS, Mount, Sighting, detect, locate, mount_in_robot
from estimator.validity import estimate_for
from scenes import CameraModel, Pose2D
from scenes.camera import check_supersample
from scenes.markers import precise_aruco_detector

if TYPE_CHECKING:
    from scenes import Scene

BASELINE = "baseline.json"
FOREST = "forest.skops"
KIND = "simtwo-bridge baseline"
FORMAT_VERSION = 1
METHODS = ("analytic", "marker-map", "forest")


class BaselineError(ValueError):
    """A baseline directory that is missing, corrupt, or not one of ours."""


class MarkerBaseline:
    """A marker-based pose estimator (an `estimator.estimate.Estimator`); images are RGB
    uint8 (H, W, 3) of any size with the camera's field of view (the camera matrix follows
    the size)."""

    def __init__(
        self,
        method: str,
        focal_length: float,
        mount: Mount,
        attitude: str,
        *,
        corners: dict[int, np.ndarray] | None = None,
        forest: Any = None,
        ids: list[int] | None = None,
        sizes: dict[int, float] | None = None,
        fusion: str = "joint",
        input_size: tuple[int, int] = DEFAULT_SIZE,
        supersample: int = 1,
        info: dict[str, Any] | None = None,
    ) -> None:
        if method not in METHODS:
            raise ValueError(f"method {method!r}: expected one of {', '.join(METHODS)}")
        if fusion not in FUSIONS:
            raise ValueError(f"fusion {fusion!r}: expected one of {', '.join(FUSIONS)}")
        self.method, self.focal_length, self.mount = method, focal_length, mount
        self.attitude = attitude  # how the robot stood: renders for it should match
        self.corners, self.forest, self.ids, self.sizes = corners, forest, ids, sizes
        self.fusion = fusion
        self.input_size = input_size  # what a renderer should give it (any size works)
        self.supersample = supersample  # samples per pixel of the renders it learnt from
        self.info = info or {}
        if forest is not None:
            forest.set_params(n_jobs=1)  # one image at a time: threads cost more than they give
        self._detector = precise_aruco_detector()
        self._k: dict[tuple[int, int], np.ndarray] = {}

    @property
    def metrics(self) -> dict[str, Any]:
        """Its test errors, as a model's metrics.json holds them ({} when not measured)."""
        return self.info.get("metrics", {})

    @property
    def trained_on(self) -> TrainedOn:
        """The dataset it learnt from (the ``dataset`` section compare writes; none for the
        analytic method), with the scene, attitude and samples per pixel it was made for."""
        return replace(TrainedOn.from_dict(self.info.get("dataset")),
                       scene_hash=self.info.get("scene_hash"), attitude=self.attitude,
                       supersample=self.supersample)  # fmt: skip

    @property
    def name(self) -> str:
        return self.method if self.method == "forest" else f"{self.method} ({self.fusion})"

    def camera_matrix(self, width: int, height: int) -> np.ndarray:
        """K (OpenCV convention) of images of this size."""
        if (width, height) not in self._k:
            model = CameraModel(focal_length=self.focal_length).resized(width, height)
            self._k[width, height] = model.intrinsics()
        return self._k[width, height]

    def sightings(self, rgb: np.ndarray) -> list[Sighting]:
        """The markers decoded in the image."""
        return detect(as_rgb(rgb), self._detector)

    def locate(self, sightings: list[Sighting], size: tuple[int, int]) -> np.ndarray:
        """(x m, y m, θ rad) from the markers seen in an image of `size` (w, h); NaN when
        they do not give one."""
        return self.locate_all([sightings], size)[0]

    def locate_all(self, sightings: Sequence[list[Sighting]], size: tuple[int, int]) -> np.ndarray:
        """`locate` for many images of one size at once (a forest predicts them in one
        batch): (N, 3), NaN rows where none."""
        k = self.camera_matrix(*size)
        poses = np.full((len(sightings), 3), np.nan)
        if self.method != "forest":
            for i, seen in enumerate(sightings):
                pose = locate(seen, self.corners, k, self.mount, self.fusion)
                if pose is not None:
                    poses[i] = pose.x, pose.y, pose.theta
            return poses
        shown = [i for i, sl in enumerate(sightings) if any(s.id in self.sizes for s in sl)]
        if shown:
            rows = np.stack([marker_features(sightings[i], self.ids, self.sizes, k) for i in shown])
            poses[shown] = forest_poses(self.forest, rows)
        return poses

    def predict_batch(self, images: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Poses (N, 3) of (x m, y m, θ rad); a row of NaN where the markers give none."""
        out = np.full((len(images), 3), np.nan)
        by_size: dict[tuple[int, int], list[int]] = {}
        for i, im in enumerate(images):
            by_size.setdefault((im.shape[1], im.shape[0]), []).append(i)
        for size, idx in by_size.items():
            out[idx] = self.locate_all([self.sightings(images[i]) for i in idx], size)
        return out

    def marker_pose(self, rgb: np.ndarray) -> np.ndarray:
        """(x m, y m, θ rad) from the markers decoded in one image, at its own size (NaN where
        they give none)."""
        rgb = as_rgb(rgb)
        return self.locate(self.sightings(rgb), (rgb.shape[1], rgb.shape[0]))

    def predict(self, rgb: np.ndarray, markers: int | None = None) -> Estimate:
        """The pose of the robot that saw `rgb`, with the markers that decode in SimTwo's
        640×480 frame of the view (`markers` where the caller counted them, as
        `PoseEstimator.predict`). Where the markers of the image give no pose, the estimate is
        flagged ambiguous whatever the count, and its pose (0, 0, 0) means nothing."""
        pose = self.marker_pose(rgb)
        if not np.isfinite(pose).all():
            return replace(estimate_for((0.0, 0.0, 0.0), rgb, markers), ambiguous=True)
        return estimate_for(pose, rgb, markers)


def analytic(scene: Scene, attitude: str = "rest", fusion: str = "joint") -> MarkerBaseline:
    """The analytic baseline of a scene: its decodable markers' corners, its camera."""
    if scene.camera is None:
        raise ValueError(f"scene {scene.folder} has no <camera> shell")
    corners = {m.id: np.asarray(m.corners, dtype=float) for m in scene.markers if not m.mirrored}
    info = {"scene_hash": scene.content_hash}
    return MarkerBaseline("analytic", scene.camera.focal_length, mount_in_robot(scene, attitude),
                          attitude, corners=corners, fusion=fusion, info=info)  # fmt: skip


def observe(
    folder: Path, files: Sequence[str], progress: bool = True, desc: str = "markers"
) -> list[list[Sighting]]:
    """The markers decoded in each image of a dataset (sub-pixel corners)."""
    detector = precise_aruco_detector()
    bar = tqdm(files, desc=desc, unit="image", disable=not progress, leave=False)
    return [detect(load_image(folder / f), detector) for f in bar]


def train_baseline(
    method: str,
    scene: Scene,
    attitude: str,
    size: tuple[int, int],
    sightings: Sequence[list[Sighting]],
    poses: np.ndarray,
    seed: int = 0,
    trees: int = 100,
    supersample: int = 1,
) -> MarkerBaseline:
    """A marker-map or forest baseline learnt from images (`sightings` of each, `poses` (N, 3)
    x m, y m, θ rad) of a scene rendered at `size` (w, h) with the robot as `attitude` and
    `supersample` × `supersample` samples per pixel."""
    mount = mount_in_robot(scene, attitude)
    focal = scene.camera.focal_length
    k = CameraModel(focal_length=focal).resized(*size).intrinsics()
    info: dict[str, Any] = {"scene_hash": scene.content_hash, "images": len(poses)}
    if method == "marker-map":
        observations = [(Pose2D(*p), s) for p, s in zip(poses, sightings, strict=True)]
        corners, counts = learn_map(observations, k, mount)
        info["sightings"] = {str(i): n for i, n in counts.items()}
        return MarkerBaseline(method, focal, mount, attitude, corners=corners, input_size=size,
                              supersample=supersample, info=info)  # fmt: skip
    if method != "forest":
        raise ValueError(f"method {method!r}: only marker-map and forest are trained")
    decodable = [m for m in scene.markers if not m.mirrored]
    ids = [m.id for m in decodable]
    sizes = {m.id: m.size for m in decodable}
    seen = np.array([any(s.id in sizes for s in sl) for sl in sightings])
    if seen.sum() < 2:
        raise ValueError(f"{int(seen.sum())} training images show a marker: too few for a forest")
    shown = [sl for sl, ok in zip(sightings, seen, strict=True) if ok]
    rows = np.stack([marker_features(sl, ids, sizes, k) for sl in shown])
    forest = fit_forest(rows, np.asarray(poses)[seen], seed, trees)
    info["trees"] = trees
    return MarkerBaseline(method, focal, mount, attitude, forest=forest, ids=ids, sizes=sizes,
                          input_size=size, supersample=supersample, info=info)  # fmt: skip


def save_baseline(folder: str | Path, b: MarkerBaseline) -> Path:
    """Write `b` into `folder` (created): baseline.json and, for a forest, forest.skops; each
    written under a temporary name and renamed."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    d: dict[str, Any] = {
        "kind": KIND, "format": FORMAT_VERSION, "method": b.method, "fusion": b.fusion,
        "camera": {"focal_length": b.focal_length}, "input_size": list(b.input_size),
        "mount": b.mount.to_dict(), "attitude": b.attitude, "supersample": b.supersample,
        "info": b.info,
    }  # fmt: skip
    if b.corners is not None:
        d["markers"] = {str(i): c.tolist() for i, c in b.corners.items()}
    if b.forest is not None:
        import skops.io

        with replacing(folder / FOREST) as tmp:
            skops.io.dump(b.forest, tmp)
        d["forest"] = {"file": FOREST, "sha256": file_sha256(folder / FOREST), "ids": b.ids,
                       "sizes": {str(i): v for i, v in b.sizes.items()}}  # fmt: skip
    write_json(folder / BASELINE, d, allow_nan=False)
    return folder


def load_baseline(folder: str | Path) -> MarkerBaseline:
    """The baseline in `folder`; BaselineError naming the file and field when it does not load."""

    path = Path(folder) / BASELINE
    d = read_description(path, KIND, FORMAT_VERSION, BaselineError, "baseline directory")
    field = "method"
    try:
        method = d["method"]
        field = "mount"
        mount = Mount.from_dict(d["mount"])
        field = "markers"
        corners = None
        if "markers" in d:
            corners = {int(i): np.asarray(c, dtype=float).reshape(4, 3)
                       for i, c in d["markers"].items()}  # fmt: skip
        field = "forest"
        forest = ids = sizes = None
        if method == "forest":
            forest, ids, sizes = _load_forest(Path(folder), d["forest"])
        elif corners is None:
            raise KeyError("markers")
        field = "supersample"
        supersample = check_supersample(d.get("supersample", 1))
        field = "camera"
        return MarkerBaseline(
            method, float(d["camera"]["focal_length"]), mount, str(d.get("attitude", "rest")),
            corners=corners, forest=forest, ids=ids, sizes=sizes, fusion=d.get("fusion", "joint"),
            input_size=tuple(d.get("input_size", DEFAULT_SIZE)),
            supersample=supersample, info=d.get("info", {}),
        )  # fmt: skip
    except BaselineError:
        raise
    except (AttributeError, KeyError, TypeError, ValueError) as e:
        raise BaselineError(f'{path}: bad "{field}" field: {e!r}') from e


def _load_forest(folder: Path, d: dict) -> tuple[Any, list[int], dict[int, float]]:
    import skops.io

    path = folder / d["file"]
    if not path.is_file():
        raise BaselineError(f"{path}: missing")
    if file_sha256(path) != d["sha256"]:
        raise BaselineError(f"{path}: its SHA-256 is not the one {folder / BASELINE} records")
    try:
        untrusted = skops.io.get_untrusted_types(file=path)
        bad = [t for t in untrusted if not t.startswith(("sklearn.", "numpy."))]
        if bad:
            raise BaselineError(f"{path}: holds types other than scikit-learn's: {bad[:3]}")
        forest = skops.io.load(path, trusted=untrusted)
    except BaselineError:
        raise
    except Exception as e:  # a corrupt archive surfaces as many exception types
        raise BaselineError(f"{path}: not a readable forest ({type(e).__name__}: {e})") from e
    return forest, [int(i) for i in d["ids"]], {int(i): float(v) for i, v in d["sizes"].items()}


def is_baseline(spec: str | Path) -> bool:
    """Whether `spec` names a baseline: ``analytic`` or a directory with baseline.json."""
    return str(spec) == "analytic" or (Path(spec) / BASELINE).is_file()


def load_estimator(
    spec: str | Path,
    scene: Scene | None = None,
    runtime: str = "torch",
    threads: int | None = None,
    device: str = "auto",
) -> Estimator:
    """Any pose estimator by name: ``analytic`` (the scene's, default the bundled one), a
    baseline directory, or a CNN model directory (`PoseEstimator.load` on `device`, warning
    when it was trained on another scene than `scene`). A marker baseline runs on the CPU."""
    if str(spec) == "analytic":
        import scenes

        return analytic(scene if scene is not None else scenes.load(scenes.BUNDLED_SCENE))
    if (Path(spec) / BASELINE).is_file():
        return load_baseline(spec)
    from estimator.model.inference import PoseEstimator

    scene_hash = None if scene is None else scene.content_hash
    return PoseEstimator.load(spec, scene_hash, runtime, threads, device=device)
