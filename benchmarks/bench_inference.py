"""Inference time per image and model size: the paper's preset against the default, same run.

Usage: python benchmarks/bench_inference.py [--repeats N] [--threads T] [--model DIR ...]
                                             [--fuse-markers]

Builds both architectures as `simtwo-bridge train` does (VGG16 with random weights: the
weights do not change the arithmetic) and times, at batch 1 on one camera image:
- the network on a prepared tensor (the paper's "preprocessed image" time),
- the whole pose from RGB uint8 (normalisation and network),
for the paper preset as this project builds it (one VGG16 pass shared by both heads) and as
the paper ran it (two separate VGG16 models, one per target), and for the default. Sizes are
those of the state_dict as saved in weights.pt. `--model DIR` adds trained model directories,
each also run in onnxruntime (as `simtwo-bridge serve` runs it; size: model.onnx).
`--fuse-markers` also times, for each such model in onnxruntime, a whole served estimate
(`predict`: the pose and the marker count) on renders of the bundled scene that show
markers, alone and fused with the analytic marker method (`estimator.markers.fusion`): decoding,
PnP and the weighted mean. Prints a Markdown table for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import datetime
import io
import math
import platform
import statistics
import time
from functools import partial
from pathlib import Path

import numpy as np
import torch

from estimator.data.dataset import DEFAULT_SIZE
from estimator.model.backbones import feature_shape
from estimator.model.export import ONNX_FILE
from estimator.model.inference import PoseEstimator, time_inference
from estimator.model.modeldir import LoadedModel, ModelInfo, build_model, network_info
from estimator.model.network import frozen
from estimator.training.config import PRESET_CONFIGS

SERVED_RENDERS = 20  # --fuse-markers: random poses rendered to time a served estimate on


def _net(preset: str) -> tuple[dict, tuple[int, int]]:
    cfg = PRESET_CONFIGS[preset]
    size = cfg.input_size or DEFAULT_SIZE
    shape = feature_shape(cfg.backbone, size[1], size[0])
    net = network_info(cfg.backbone, size, 0, cfg.head, cfg.coding, cfg.targets, cfg.joint, shape)
    return net, size


def _size_mb(model: torch.nn.Module) -> float:
    buf = io.BytesIO()
    torch.save(model.state_dict(), buf)
    return buf.tell() / 1e6


def _median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1000


def _served(est: PoseEstimator, folder: str, repeats: int, mb: float) -> list[tuple]:
    """Rows timing `est.predict` on renders of random free poses of the bundled scene (as
    `collect --random`, seeded), alone and fused with the scene's analytic marker method."""
    import scenes
    from estimator.data.freespace import free_space
    from estimator.data.sampling import make_spec, poses
    from estimator.markers.fusion import with_markers

    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    jobs = poses(make_spec(space, random=SERVED_RENDERS, seed=5), space)
    w, h = est.input_size
    with scenes.World(scene, width=w, height=h, attitude=est.attitude,
                      supersample=est.supersample) as world:  # fmt: skip
        images = [world.render(scenes.Pose2D(j.x, j.y, j.theta)) for j in jobs]
    fused = with_markers(est, scene)
    rows = []
    for name, e in (("served estimate", est), ("fused with the markers", fused)):
        seen = sum(e.predict(im).markers > 0 for im in images)  # and a warm-up
        ms = statistics.median(
            _median_ms(partial(e.predict, im), max(1, repeats // len(images))) for im in images
        )
        rows.append((f"{folder}, onnxruntime, {name} ({seen} of {len(images)} renders show "
                     "markers)", f"{w}×{h}", math.nan, ms, mb))  # fmt: skip
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    ap.add_argument("--model", action="append", default=[], help="a trained model directory")
    ap.add_argument("--fuse-markers", action="store_true",
                    help="also time each --model's served estimate alone and fused")  # fmt: skip
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    rows = []
    for preset in ("paper", "default"):
        torch.manual_seed(0)
        net, (w, h) = _net(preset)
        model = frozen(build_model(net))
        est = PoseEstimator(
            LoadedModel(Path("."), model, ModelInfo.from_dict({"network": net}, Path(".")))
        )
        images = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(5)]
        t = time_inference(est, images, repeats=max(1, args.repeats // 5))
        size = _size_mb(model)
        rows.append((f"{preset} (as built here)", f"{w}×{h}", t["network_ms"], t["pose_ms"], size))
        if preset == "paper":
            # The paper's two models each run their own VGG16 and carry their own copy of it.
            x = model.preprocess(torch.from_numpy(images[0].astype(np.float32))[None])
            with torch.inference_mode():
                trunk_ms = _median_ms(partial(model.trunk, x), args.repeats)
            vgg_mb = _size_mb(model.trunk)
            rows.append(
                ("paper (as the paper ran it: 2 models)", f"{w}×{h}", t["network_ms"] + trunk_ms,
                 t["pose_ms"] + trunk_ms, size + vgg_mb)
            )  # fmt: skip
    for folder in args.model:
        est = PoseEstimator.load(folder)
        w, h = est.input_size
        images = [rng.integers(0, 256, (h, w, 3), dtype=np.uint8) for _ in range(5)]
        t = time_inference(est, images, repeats=max(1, args.repeats // 5))
        rows.append((folder, f"{w}×{h}", t["network_ms"], t["pose_ms"], _size_mb(est.model)))
        # The same graph in onnxruntime, as `serve` runs it (the network alone is not split
        # out there: its time is the pose's less the normalisation, a fraction of a ms).
        fast = PoseEstimator.load(folder, runtime="onnx", threads=torch.get_num_threads())
        pose_ms = _median_ms(partial(fast.predict_batch, images[:1]), args.repeats)
        onnx_mb = (Path(folder) / ONNX_FILE).stat().st_size / 1e6
        rows.append((f"{folder}, onnxruntime", f"{w}×{h}", math.nan, pose_ms, onnx_mb))
        if args.fuse_markers:
            rows += _served(fast, folder, args.repeats, onnx_mb)
    base = rows[1]  # the paper as it ran
    print(
        f"{datetime.date.today()}, {platform.machine()}, {torch.get_num_threads()} torch "
        f"threads, torch {torch.__version__}; batch 1, median of {args.repeats}\n"
    )
    print("| model | input | network [ms] | pose from RGB [ms] | speed-up vs paper | size [MB] "
          "| smaller |")  # fmt: skip
    print("|---|---|--:|--:|--:|--:|--:|")
    for name, size_px, net_ms, pose_ms, mb in rows:
        print(
            f"| {name} | {size_px} | {'—' if math.isnan(net_ms) else f'{net_ms:.1f}'} "
            f"| {pose_ms:.1f} | {base[3] / pose_ms:.1f}× "
            f"| {mb:.1f} | {base[4] / mb:.1f}× |"
        )


if __name__ == "__main__":
    main()
