"""Collecting a dataset: render every pose of a sampling spec, in parallel, resumably.

Each worker process holds its own PyBullet world. A worker writes an image under a temporary
name and renames it into place; the main process appends the image's manifest row once the
image exists. So an interrupted run (Ctrl-C, SIGTERM, a killed process) leaves complete
images and rows only; rerunning the same command drops images without a row, keeps the
rest and renders what is missing. The finished manifest is sorted by pose index, so a
resumed collection equals an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import copy
import datetime
import importlib.metadata
import itertools
import multiprocessing
import os
import signal
import tempfile
import time
from collections import Counter
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
from filelock import FileLock, Timeout
from tqdm import tqdm

import scenes
from estimator.data.ambiguity import AmbiguityJudge
from estimator.data.dataset import (
    DEFAULT_SIZE,
    FORMAT_VERSION,
    IMAGES,
    DatasetError,
    ManifestAppender,
    Row,
    read_dataset_json,
    read_manifest,
    write_dataset_json,
    write_manifest,
)
from estimator.data.freespace import FREE_SPACE_RULE, free_space
from estimator.data.sampling import PoseJob, SamplingSpec, poses
from scenes.camera import SIMTWO_FRAME, check_supersample
from scenes.markers import decoded_ids

# Poses per task sent to a worker: large enough that the pool's own messaging costs little,
# small enough that an interruption loses few images.
_CHUNK = 16
_LOCK = ".lock"
# Fields of dataset.json that must match for a rerun to resume the same collection.
_IDENTITY = ("scene", "sampling", "image", "renderer", "attitude", "supersample")


@dataclass(frozen=True)
class CollectResult:
    """What a collection did: images in the dataset, made by this run, ambiguous ones;
    seconds in all, and from the first image made to the last (the steady rate)."""

    folder: Path
    images: int
    rendered: int
    ambiguous: int
    seconds: float
    steady_seconds: float = 0.0


@dataclass(frozen=True)
class CollectPlan:
    """A collection before it runs (`plan_collection`): the dataset folder, the poses to be
    in it (the spec's, or its shard's), how many of them an earlier run there finished, the
    dataset.json it will write, and the image settings."""

    folder: Path
    spec: SamplingSpec
    jobs: list[PoseJob]
    done: int
    info: dict[str, Any]
    size: tuple[int, int]
    look: tuple[str, str, int]  # renderer, attitude, supersample

    @property
    def todo(self) -> int:
        """Images left to render."""
        return len(self.jobs) - self.done


def collect(
    scene_path: str | Path,
    out: str | Path,
    spec: SamplingSpec,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    workers: int | None = None,
    keep_ambiguous: bool = False,
    renderer: str = "tiny",
    attitude: str = "rest",
    supersample: int = 1,
    progress: bool = True,
) -> CollectResult:
    """Collect (or resume collecting) the dataset of `spec` into `out`.

    size: stored image (width, height) in pixels; workers: processes (default: the CPUs
    this process may use); attitude: the robot as it rests on the floor ("rest", what
    SimTwo's running physics shows) or as its file places it ("placed"; `scenes.World`);
    supersample: samples per pixel along each axis, k > 1 anti-aliases (`scenes.World`).
    Raises DatasetError when `out` holds another collection or cannot be written.
    """
    start = time.perf_counter()
    plan = plan_collection(scene_path, out, spec, size=size, keep_ambiguous=keep_ambiguous,
                           renderer=renderer, attitude=attitude,
                           supersample=supersample)  # fmt: skip
    return run_collection(plan, workers=workers, progress=progress, start=start)


def plan_collection(
    scene_path: str | Path,
    out: str | Path,
    spec: SamplingSpec,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    keep_ambiguous: bool = False,
    renderer: str = "tiny",
    attitude: str = "rest",
    supersample: int = 1,
) -> CollectPlan:
    """What `collect` with these arguments would do, found without rendering or writing:
    the poses after the free-space rule and the shard, and those an earlier run into `out`
    finished. Raises DatasetError as `collect` does (no camera, no free spot, `out` holding
    another collection or other files)."""
    check_supersample(supersample)  # before any folder is made or worker started
    scene = scenes.load(scene_path, markers=False)  # the workers find the markers
    if scene.camera is None:
        raise DatasetError(f"{scene_path}: the scene has no robot camera to collect with")
    space = free_space(scene, scene.camera.robot)
    jobs = poses(spec, space)
    if not jobs and not (spec.shard and poses(replace(spec, shard=None), space)):
        # (A shard may be empty when N exceeds the poses: it then completes with none.)
        raise DatasetError(f"region {spec.region}: no spot there is free for the robot")
    info = _info(scene, spec, size, renderer, space.radius, keep_ambiguous, len(jobs))
    info["attitude"] = attitude
    info["supersample"] = supersample
    folder = Path(out)
    _, done = _finished(folder, info, jobs)
    return CollectPlan(folder, spec, jobs, len(done), info, tuple(size),
                       (renderer, attitude, supersample))  # fmt: skip


def run_collection(
    plan: CollectPlan, *, workers: int | None = None, progress: bool = True,
    start: float | None = None,
) -> CollectResult:  # fmt: skip
    """Collect what `plan` (`plan_collection`) says; `start`: when the run began
    (`time.perf_counter`), for the seconds reported."""
    start = time.perf_counter() if start is None else start
    with _locked(_prepare(plan.folder)):
        return _collect(plan, workers, progress, start)


# Renders timed for an estimate of a collection's time, after one that warms the renderer.
_TIMED_RENDERS = 5
# What several workers get of one's rate each (they share the memory bus, the main process
# writes the manifest): measured on the 2-core machine, 2 workers over the whole field made
# 127 images/s where one worker's timed rate, doubled, said 180.
_SHARED = 0.7


def estimate_seconds(plan: CollectPlan, workers: int | None = None) -> float:
    """About how long `plan` takes to collect with `workers` processes: a world built here as
    a worker builds it, a few of the plan's poses rendered, judged and written (to a
    temporary folder), timed, and the rate extrapolated over the images left and the
    processes that run at once (no more than the CPUs)."""
    if not plan.todo:
        return 0.0
    jobs = plan.jobs  # spread over them: some poses take the 640×480 judge, some not
    sample = jobs[:: max(1, len(jobs) // (_TIMED_RENDERS + 1))][: _TIMED_RENDERS + 1]
    with tempfile.TemporaryDirectory() as tmp:
        begin = time.perf_counter()
        _worker_init(plan.info["scene"]["path"], tmp, plan.size, plan.look)
        try:
            render_job(sample[0])  # the first render sets the renderer up
            ready = time.perf_counter()
            for job in sample[1:]:
                render_job(job)
            per_image = (time.perf_counter() - ready) / max(len(sample) - 1, 1)
        finally:
            _close_state()
    running = min(worker_count(workers, plan.todo), usable_cpus())
    scaling = running * (_SHARED if running > 1 else 1.0)
    return (ready - begin) + per_image * plan.todo / scaling


def _collect(plan: CollectPlan, workers: int | None, progress: bool, start: float) -> CollectResult:
    folder, jobs, info = plan.folder, plan.jobs, copy.deepcopy(plan.info)  # a plan may run again
    done = _recover(folder, info, jobs)
    todo = [j for j in jobs if j.index not in done]
    counts: Counter[str] = Counter()
    bar = tqdm(total=len(jobs), initial=len(done), unit="img", disable=not progress,
               desc=f"collect {folder.name}", smoothing=0.05)  # fmt: skip
    appender = ManifestAppender(folder)
    first = last = 0.0
    try:
        with _terminate_on_sigterm():
            scene_path = info["scene"]["path"]
            for row, step in _run(todo, scene_path, folder, plan.size, plan.look, workers):
                last = time.perf_counter()
                first = first or last
                appender.append(row)
                done[row.index] = row
                counts[step] += 1
                bar.update()
    finally:
        appender.close()
        bar.close()
    rows = [done[j.index] for j in jobs]
    write_manifest(folder, rows)
    info["status"] = "complete"
    info["updated"] = _now()
    info["counts"] = {
        "images": len(rows),
        "ambiguous": sum(r.ambiguous for r in rows),
        "spots": len({(r.ix, r.iy) for r in rows}) if not plan.spec.random else len(rows),
    }
    info["ambiguity"]["decided_by_last_run"] = dict(counts)
    write_dataset_json(folder, info)
    return CollectResult(
        folder=folder,
        images=len(rows),
        rendered=len(todo),
        ambiguous=info["counts"]["ambiguous"],
        seconds=time.perf_counter() - start,
        steady_seconds=last - first,
    )


def _prepare(folder: Path) -> Path:
    try:
        (folder / IMAGES).mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise DatasetError(f"{folder}: cannot write the dataset there: {e.strerror or e}") from e
    return folder


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _version() -> str:
    try:
        return importlib.metadata.version("simtwo-bridge")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _info(
    scene: scenes.Scene,
    spec: SamplingSpec,
    size: tuple[int, int],
    renderer: str,
    radius: float,
    keep_ambiguous: bool,
    poses_total: int,
) -> dict[str, Any]:
    camera = scenes.CameraModel(focal_length=scene.camera.focal_length).resized(*size)
    return {
        "format": FORMAT_VERSION,
        "scene": {"path": str(scene.folder), "content_hash": scene.content_hash},
        "sampling": spec.to_json(),
        "image": {"width": size[0], "height": size[1], "format": "png"},
        "renderer": renderer,
        "camera": {
            "robot": scene.robots[scene.camera.robot].name,
            "focal_length": scene.camera.focal_length,
            "K": camera.intrinsics().round(6).tolist(),
            "simtwo_frame": list(SIMTWO_FRAME),
        },
        "free_space": {"rule": FREE_SPACE_RULE, "robot_radius_m": round(radius, 6)},
        "ambiguity": {
            "rule": "ambiguous = no DICT_5X5_1000 marker decoded by OpenCV's ArUco detector "
            "(default parameters) in SimTwo's 640x480 frame of the pose, whatever the stored size",
        },
        "keep_ambiguous": keep_ambiguous,
        "poses": poses_total,
        "software": {"simtwo-bridge": _version(), "opencv": cv2.__version__},
        "status": "incomplete",
        "created": _now(),
        "updated": _now(),
    }


def identity(info: dict[str, Any], key: str) -> Any:
    """What field `key` of a dataset.json says for telling collections apart (defaults of
    fields older datasets lack filled in)."""
    # The scene is the same scene wherever its folder is: compare its content only.
    value = info.get(key)
    if key == "attitude" and value is None:
        return "placed"  # datasets from before the attitude was recorded
    if key == "supersample" and value is None:
        return 1  # datasets from before supersampling
    return value.get("content_hash") if key == "scene" and isinstance(value, dict) else value


def _finished(
    folder: Path, info: dict[str, Any], jobs: list[PoseJob]
) -> tuple[dict[str, Any] | None, dict[int, Row]]:
    """What an earlier run of this collection left in `folder`, read only: its dataset.json
    (None for none) and the rows of the poses it finished. DatasetError when the folder
    holds another collection, or files of no collection."""
    if not folder.is_dir():
        return None, {}
    old = read_dataset_json(folder)
    if old is not None:
        for key in _IDENTITY:
            if identity(old, key) != identity(info, key):
                raise DatasetError(
                    f"{folder}: holds another collection ({key} differs: {old.get(key)} "
                    f"there, {info[key]} asked); choose another --out or remove it"
                )
    elif any(p.name not in (IMAGES, _LOCK) for p in folder.iterdir()) or (
        (folder / IMAGES).is_dir() and any((folder / IMAGES).iterdir())
    ):
        # Never clean up a folder we did not make.
        raise DatasetError(f"{folder}: not empty and not a dataset; choose another --out")
    wanted = {j.index: j for j in jobs}
    done: dict[int, Row] = {}
    for row in read_manifest(folder, tolerate_torn_end=True):
        job = wanted.get(row.index)
        path = folder / row.file
        # An empty file is what an OS crash can leave of an image renamed before its data.
        if job is not None and job.file == row.file and path.is_file() and path.stat().st_size:
            done[row.index] = row
    return old, done


def _recover(folder: Path, info: dict[str, Any], jobs: list[PoseJob]) -> dict[int, Row]:
    """Check an existing collection is this one and keep what it finished."""
    old, done = _finished(folder, info, jobs)
    if old is not None:
        info["created"] = old.get("created", info["created"])
    write_dataset_json(folder, info)  # first: from now on the folder is known as this collection's
    # Images without a row (in flight when the run stopped) and temporary files go.
    keep = {folder / r.file for r in done.values()}
    for path in (folder / IMAGES).rglob("*"):
        if path.is_file() and path not in keep:
            path.unlink()
    write_manifest(folder, sorted(done.values(), key=lambda r: r.index))
    return done


@contextlib.contextmanager
def _locked(folder: Path) -> Iterator[None]:
    """Hold the folder's lock: two collections writing one folder would undo each other."""
    try:
        with FileLock(folder / _LOCK, blocking=False):
            yield
    except Timeout as e:
        raise DatasetError(f"{folder}: another collection is writing there") from e


@contextlib.contextmanager
def _terminate_on_sigterm() -> Iterator[None]:
    """Turn SIGTERM (a batch scheduler stopping the job) into KeyboardInterrupt."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# --- workers ------------------------------------------------------------------------------

_STATE: dict[str, Any] = {}


def _worker_init(scene_path: str, folder: str, size: tuple[int, int],
                 look: tuple[str, str, int]) -> None:  # fmt: skip
    if multiprocessing.parent_process() is not None:
        # One process per core already: OpenCV's own threads would only contend.
        cv2.setNumThreads(1)
        # Ctrl-C is the main process's to handle (it stops the pool); a POSIX child inherits
        # the ignored signal, a spawned Windows one does not.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    scene = scenes.load(scene_path)
    renderer, attitude, supersample = look
    world = scenes.World(scene, width=size[0], height=size[1], renderer=renderer,
                         attitude=attitude, supersample=supersample)  # fmt: skip
    _STATE.update(
        world=world,
        judge=AmbiguityJudge(world, scene),
        detector=scenes.aruco_detector(),
        folder=Path(folder),
    )


def render_job(job: PoseJob) -> tuple[Row, str]:
    """Render one pose in this worker's world, write its image, return its row."""
    world: scenes.World = _STATE["world"]
    world.set_robot_pose(world.camera_robot, scenes.Pose2D(job.x, job.y, job.theta))
    camera = world.camera_pose()
    image, bodies = world.render_with_bodies(camera)
    ids = decoded_ids(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), _STATE["detector"])
    ambiguous, step = _STATE["judge"].decide(camera, ids, bodies)
    path = _STATE["folder"] / job.file
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp.png")
    if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"cannot write {tmp}")
    os.replace(tmp, path)  # the image exists whole or not at all
    row = Row(job.index, job.file, job.x, job.y, job.theta, job.ix, job.iy, job.k,
              tuple(ids), ambiguous)  # fmt: skip
    return row, step


def _run(
    jobs: list[PoseJob],
    scene_path: str,
    folder: Path,
    size: tuple[int, int],
    look: tuple[str, str, int],
    workers: int | None,
) -> Iterable[tuple[Row, str]]:
    if not jobs:
        return
    workers = worker_count(workers, len(jobs))
    init_args = (scene_path, str(folder), size, look)
    if workers == 1:
        _worker_init(*init_args)
        try:
            yield from map(render_job, jobs)
        finally:
            _close_state()
        return
    chunks = [jobs[i : i + _CHUNK] for i in range(0, len(jobs), _CHUNK)]
    # Spawned children inherit an ignored SIGINT, so Ctrl-C reaches the main process only.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        pool = ProcessPoolExecutor(
            workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init,
            initargs=init_args,
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    try:
        pending: set = set()
        queue = iter(chunks)
        while True:
            # A few chunks per worker in flight: enough to keep them busy, few to lose.
            for chunk in itertools.islice(queue, 3 * workers - len(pending)):
                pending.add(pool.submit(_render_chunk, chunk))
            if not pending:
                break
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield from future.result()
    except BrokenProcessPool as e:
        raise DatasetError(
            f"{folder}: a render process died (out of memory?); what is written is kept, "
            "rerun the same command to resume"
        ) from e
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _render_chunk(jobs: list[PoseJob]) -> list[tuple[Row, str]]:
    return [render_job(job) for job in jobs]


def worker_count(workers: int | None, jobs: int) -> int:
    """The render processes a collection of `jobs` images starts for `workers` asked (None:
    one per usable CPU): no more than the images."""
    return max(1, min(workers or usable_cpus(), jobs))


def usable_cpus() -> int:
    """CPUs this process may run on (a batch scheduler's allocation, not the machine's)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _close_state() -> None:
    world = _STATE.pop("world", None)
    if world is not None:
        world.close()
    _STATE.clear()
