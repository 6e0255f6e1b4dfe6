"""How fast this machine does what a fit does: render, cache trunk features, train an epoch.

A fit's budget is spent on these three; `calibrate` times each on a handful of items, so
that `plan.make_plan` can size the renders and epochs to the budget. Every renderer that
loads here is timed (TinyRenderer always; PyBullet's EGL plugin where it loads, on the GPU
of a machine that has one) and the faster one is kept.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from estimator.data.dataset import DEFAULT_SIZE
from estimator.data.sampling import SamplingSpec

# What the timed pieces leave out, measured once per image: the PNG decode and the resize
# before the trunk (cv2), a few milliseconds at most; timed too, on a synthetic image.
_WARM = 1  # untimed first passes: allocations, kernel choices
_TIMED = 3
_EPOCH_BATCHES = 4  # batches in each timed epoch


@dataclass(frozen=True)
class Calibration:
    """Seconds per image of each of a fit's parts on this machine.

    renderer: the faster renderer (`renderers`: each one tried, seconds per image with the
    workers running at once, None where it would not load). render_s: that renderer's.
    features_s[k]: caching the trunk's features of one image for k fine-tuned blocks
    (decode included). epoch_s[k]: one training image through one epoch with k fine-tuned
    blocks (forward, backward and step on its batch share). device: torch's. seconds: the
    calibration's own wall time.
    """

    device: str
    workers: int
    renderer: str
    renderers: dict[str, float | None]
    render_s: float
    features_s: dict[int, float]
    epoch_s: dict[int, float]
    batch_size: int
    seconds: float

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["features_s"] = {str(k): v for k, v in self.features_s.items()}
        d["epoch_s"] = {str(k): v for k, v in self.epoch_s.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Calibration:
        d = dict(d)
        d["features_s"] = {int(k): float(v) for k, v in d["features_s"].items()}
        d["epoch_s"] = {int(k): float(v) for k, v in d["epoch_s"].items()}
        return cls(**d)


def calibrate(
    scene: str | Path,
    region: tuple[float, float, float, float] | None,
    *,
    device: str = "auto",
    workers: int | None = None,
    blocks: tuple[int, ...] = (1, 2),
    batch_size: int = 64,
    renderers: tuple[str, ...] = ("tiny", "egl"),
    log: Callable[[str], None] = print,
) -> Calibration:
    """Time a fit's parts on this machine, for a collection of `scene` over `region` (None:
    the whole field) with `workers` processes, and training on `device` with `blocks`
    fine-tuned blocks and batches of `batch_size`."""
    from estimator.data.collect import usable_cpus, worker_count
    from estimator.device import resolve_device

    start = time.perf_counter()
    dev = resolve_device(device)
    running = min(worker_count(workers, 10**6), usable_cpus())
    times = {r: _render_seconds(scene, region, r, running) for r in renderers}
    usable = {r: t for r, t in times.items() if t is not None}
    if not usable:
        raise RuntimeError(f"{scene}: no renderer works here ({', '.join(renderers)})")
    renderer = min(usable, key=usable.__getitem__)
    tried = ", ".join(
        f"{r} {1 / t:.0f} images/s" if t else f"{r} unavailable" for r, t in times.items()
    )
    log(f"renderers: {tried}; using {renderer}")
    features, epochs = {}, {}
    for k in blocks:
        features[k], epochs[k] = _network_seconds(k, dev, batch_size)
    return Calibration(str(dev), running, renderer, times, usable[renderer], features, epochs,
                       batch_size, time.perf_counter() - start)  # fmt: skip


def _render_seconds(
    scene: str | Path, region: tuple | None, renderer: str, running: int
) -> float | None:
    """Wall seconds per stored image with `running` workers rendering at once, from
    `collect.estimate_seconds` (a world built, a few poses rendered, judged and written);
    None when the renderer does not load here."""
    import scenes
    from estimator.data.collect import estimate_seconds, plan_collection
    from estimator.data.freespace import free_space
    from estimator.data.sampling import make_spec
    from scenes._quiet import quiet_output

    probe = 10_000  # poses the estimate extrapolates to: its start-up then weighs little
    loaded = scenes.load(scene, markers=False)
    spec: SamplingSpec = make_spec(free_space(loaded, loaded.camera.robot), region=region,
                                   random=probe, seed=0)  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        plan = plan_collection(scene, Path(tmp) / "probe", spec, renderer=renderer)
        try:
            with quiet_output():  # the EGL plugin names its device on stderr
                seconds = estimate_seconds(plan, running)
        except (RuntimeError, ValueError, OSError):
            return None  # e.g. the EGL plugin is not there or finds no display device
    return seconds / probe


def _network_seconds(blocks: int, device, batch_size: int) -> tuple[float, float]:
    """(features, epoch) seconds per image with `blocks` fine-tuned blocks on `device`: the
    trunk on a batch of images of the stored size (decode and preprocessing included), and
    an epoch of training on cached features, per image of the dataset (a fit trains on 90 %
    of them and validates on 5 %)."""
    import torch

    from estimator.device import autocast, mixed_precision
    from estimator.fit.plan import SPLIT
    from estimator.model.backbones import build_backbone, preprocess
    from estimator.model.features import BATCH as FEATURE_BATCH
    from estimator.model.network import Trunk, frozen
    from estimator.training.config import resolve_config, weights_path
    from estimator.training.epochs import fit
    from estimator.training.train import fresh_heads

    config = resolve_config("default", tail_blocks=blocks, batch_size=batch_size)
    backbone = build_backbone(config.backbone, weights_path(config))
    trunk = frozen(Trunk(backbone, config.cut_blocks)).to(device)
    dtype = mixed_precision(device)
    w, h = DEFAULT_SIZE
    rng = np.random.default_rng(0)
    png = cv2.imencode(".png", rng.integers(0, 256, (h, w, 3), dtype=np.uint8))[1]

    def features(n: int = FEATURE_BATCH) -> torch.Tensor:
        decoded = np.stack([cv2.imdecode(png, cv2.IMREAD_COLOR) for _ in range(n)])
        x = preprocess(config.backbone, decoded[..., ::-1]).to(device)
        with torch.inference_mode(), autocast(device, dtype):
            out = trunk(x).float()
        _sync(device)
        return out

    feats_s = _per_item(features, FEATURE_BATCH)
    batch = torch.cat([features() for _ in range(-(-batch_size // FEATURE_BATCH))])[:batch_size]
    # One real epoch loop (`epochs.fit`: batches gathered from a float16 pool, forward,
    # backward, step, then the validation pass) over _EPOCH_BATCHES batches of rows split as
    # a fit splits its images; timed from the second epoch, after the first has warmed up.
    rows = _EPOCH_BATCHES * batch_size
    pool = batch.half().repeat(_EPOCH_BATCHES, 1, 1, 1)
    poses = np.column_stack([rng.uniform(-1, 1, (rows, 2)), rng.uniform(-np.pi, np.pi, rows)])
    train_idx = np.arange(int(rows * SPLIT[0]))
    val_idx = np.arange(len(train_idx), len(train_idx) + int(rows * SPLIT[1]))
    config = replace(config, schedule="cosine", max_epochs=3, early_stop=3)
    heads = fresh_heads(config, backbone, tuple(batch.shape[1:]), poses[train_idx, :2])
    ends: list[float] = []
    fit(heads, config.targets, pool, poses, train_idx, val_idx, config, progress=False,
        on_epoch=lambda _: ends.append(time.perf_counter()), device=device)  # fmt: skip
    epoch_s = float(np.median(np.diff(ends))) / rows
    return feats_s, epoch_s


def _per_item(run: Callable[[], object], items: int) -> float:
    """Seconds per item of `run` (which handles `items`), the median of a few timed passes
    after untimed ones."""
    for _ in range(_WARM):
        run()
    passes = []
    for _ in range(_TIMED):
        begin = time.perf_counter()
        run()
        passes.append(time.perf_counter() - begin)
    return float(np.median(passes)) / items


def _sync(device) -> None:
    if device.type == "cuda":
        import torch

        torch.cuda.synchronize(device)
