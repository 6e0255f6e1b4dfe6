"""Pose estimation from one camera image with a trained model directory."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import torch

from estimator.device import autocast, describe_device, mixed_precision
from estimator.estimate import Estimate, as_rgb
from estimator.model.modeldir import LoadedModel, load_model
from estimator.options import RUNTIMES
from estimator.validity import estimate_for, frame_markers
from scenes.loader import BUNDLED_SCENE

log = logging.getLogger(__name__)
# The pose model shipped for the bundled scene (how it was made: docs/estimator.md).
BUNDLED_MODEL = BUNDLED_SCENE / "model"


class PoseEstimator:
    """A loaded pose model: `predict(rgb)` → Estimate (an `estimator.estimate.Estimator`).

    Images are RGB uint8 (H, W, 3), row 0 at the top. Any size with the camera's 4:3 field of
    view is accepted (SimTwo's 640×480 frames included): it is shrunk to the model's input size
    by area averaging; markers are counted for SimTwo's 640×480 frame of the view
    (`estimator.validity`).
    """

    def __init__(
        self,
        loaded: LoadedModel,
        runtime: str = "torch",
        threads: int | None = None,
        *,
        device: str | torch.device | None = None,
        amp: bool | None = None,
    ) -> None:
        if runtime not in RUNTIMES:
            raise ValueError(f"unknown runtime {runtime!r}; choose {' or '.join(RUNTIMES)}")
        self.loaded = loaded
        self.model = loaded.model
        self.info = loaded.info
        self.input_size = loaded.input_size
        self.attitude = loaded.attitude
        # Samples per pixel along each axis of the training renders (`scenes.World`): renders
        # made for this model must match.
        self.supersample = loaded.info.trained_on.supersample
        self.trained_on = loaded.info.trained_on
        self.metrics = loaded.info.metrics  # its test errors (model.json)
        self.runtime = runtime
        # Where PyTorch's network runs: the loaded model's own device.
        self.device = next(self.model.parameters()).device
        self.dtype = mixed_precision(self.device, amp)
        self.provider: str | None = None  # onnxruntime's execution provider, for "onnx"
        self._session = None
        if runtime == "onnx":
            from estimator.model.export import onnx_session

            spec = self.device if device is None else device
            self._session = onnx_session(loaded, threads, device=spec)
            self.provider = self._session.get_providers()[0]

    @classmethod
    def load(
        cls,
        folder: str | Path,
        scene_hash: str | None = None,
        runtime: str = "torch",
        threads: int | None = None,
        *,
        device: str | torch.device = "auto",
        amp: bool | None = None,
    ) -> PoseEstimator:
        """Read a model directory; warn when `scene_hash` is not the scene it was trained on.

        runtime: "torch" runs the network in PyTorch; "onnx" runs the same graph in
        onnxruntime (several times faster on a CPU; the graph is cached in the directory).
        threads: onnxruntime's intra-op threads (PyTorch's are set with torch.set_num_threads).
        device: where the network runs (`estimator.device.resolve_device`; for "onnx",
        `estimator.model.export.onnx_providers`); RuntimeError when it is not on this machine.
        amp: the torch runtime's mixed precision (`estimator.device.mixed_precision`: None is
        float16 on CUDA and float32 on the CPU; True on the CPU is bfloat16). The backbone's
        trunk runs in it and the heads in float32, as training feeds them the trunk's cached
        float16 features.
        """
        # onnxruntime runs the network: PyTorch's copy stays on the CPU, for export.
        loaded = load_model(folder, "cpu" if runtime == "onnx" else device)
        estimator = cls(loaded, runtime, threads, device=device, amp=amp)
        trained_on = estimator.trained_on.scene_hash
        if scene_hash is not None and trained_on not in (None, scene_hash):
            log.warning(
                "%s was trained on another scene (hash %s…, this one %s…): expect poor estimates",
                folder, str(trained_on)[:12], scene_hash[:12],
            )  # fmt: skip
        return estimator

    @property
    def runs_on(self) -> str:
        """Where the network runs, for a start-up line: ``torch on cpu (2 threads)``,
        ``onnx on CUDAExecutionProvider``; the torch runtime's mixed precision appended."""
        if self.runtime == "onnx":
            return f"onnx on {self.provider}"
        amp = f", {str(self.dtype).removeprefix('torch.')} autocast" if self.dtype else ""
        return f"torch on {describe_device(self.device)}{amp}"

    def prepare(self, rgb: np.ndarray) -> np.ndarray:
        """`rgb` at the model's input size (float32 H×W×3, values 0–255)."""
        rgb = as_rgb(rgb)
        if (rgb.shape[1], rgb.shape[0]) != self.input_size:
            (w, h), (mw, mh) = (rgb.shape[1], rgb.shape[0]), self.input_size
            if abs(w * mh - h * mw) > 0.01 * h * mw:  # resizing would distort the view
                raise ValueError(
                    f"a {w}×{h} image does not show the camera's field of view: the model "
                    f"takes {mw}×{mh} and images of that aspect ratio (SimTwo's 640×480)"
                )
            rgb = cv2.resize(rgb, self.input_size, interpolation=cv2.INTER_AREA)
        return rgb.astype(np.float32)

    @torch.inference_mode()
    def predict_batch(self, images: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
        """Poses (N, 3) of (x m, y m, theta rad) for N RGB images; no marker count."""
        batch = np.stack([self.prepare(im) for im in images])
        if self._session is not None:
            return self._session.run(None, {"rgb": batch})[0].astype(np.float64)
        return self.network(torch.from_numpy(batch)).double().numpy()

    def network(self, rgb: torch.Tensor) -> torch.Tensor:
        """The torch runtime's poses (N, 3) float32 on the CPU for prepared images (N×H×W×3
        float32 on the CPU, `prepare`): the trunk on the device under the mixed precision,
        the heads in float32. On the CPU without it, exactly `self.model(rgb)`."""
        model = self.model
        # Not pinned: for the few images of a query, pinning costs more than the copy saves.
        x = rgb.to(self.device, non_blocking=True)
        if self.dtype is None:
            return model(x).cpu()
        with autocast(self.device, self.dtype):
            features = model.trunk(model.preprocess(x))
        return model.heads(features.float()).cpu()

    def predict(self, rgb: np.ndarray, markers: int | None = None) -> Estimate:
        """The pose of the robot that saw `rgb`, with the markers that decode in SimTwo's
        640×480 frame of the view: `markers` where the caller counted them (a render's
        `AmbiguityJudge.observe`), else `estimator.validity.frame_markers(rgb)`."""
        return estimate_for(self.predict_batch([rgb])[0], rgb, markers)


def time_inference(estimator: PoseEstimator, images: list[np.ndarray], repeats: int = 3) -> dict:
    """Median milliseconds per image at batch 1: the network alone on a prepared tensor
    (``network_ms``), with preparation and normalisation (``pose_ms``), and the marker count
    of an image (``markers_ms``, `frame_markers`). Run after a warm-up call. On CUDA each
    time waits for the GPU to finish."""
    model, device, dtype = estimator.model, estimator.device, estimator.dtype
    prepared = [torch.from_numpy(estimator.prepare(im))[None].to(device) for im in images]

    def done() -> None:  # CUDA runs asynchronously: a time stops when its work is finished
        if device.type == "cuda":
            torch.cuda.synchronize(device)

    with torch.inference_mode():
        estimator.network(prepared[0])
        inputs = [model.preprocess(p) for p in prepared]

        def network(i: int) -> None:
            with autocast(device, dtype):
                features = model.trunk(inputs[i])
            model.heads(features.float())

        def pose(i: int) -> None:
            estimator.predict_batch([images[i]])

        def markers(i: int) -> None:
            frame_markers(images[i])

        out = {}
        for name, fn in (("network_ms", network), ("pose_ms", pose), ("markers_ms", markers)):
            times = []
            for _ in range(repeats):
                for i in range(len(images)):
                    t0 = time.perf_counter()
                    fn(i)
                    done()
                    times.append((time.perf_counter() - t0) * 1000.0)
            out[name] = float(np.median(times))
    out["threads"] = torch.get_num_threads()
    return out
