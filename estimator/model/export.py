"""The whole pose model as one ONNX file, for onnxruntime on the robot's own computer, and
the onnxruntime session that runs it on the CPU or, with ``onnxruntime-gpu``, on CUDA."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch

from estimator.files import file_sha256
from estimator.model.modeldir import WEIGHTS, LoadedModel, load_model

if TYPE_CHECKING:
    import onnxruntime

log = logging.getLogger(__name__)
OPSET = 18
ONNX_FILE = "model.onnx"  # in a model directory: the graph `onnx_session` runs, made on demand
_WEIGHTS_KEY = "simtwo_bridge.weights_sha256"
CUDA_PROVIDER = "CUDAExecutionProvider"  # listed by the onnxruntime-gpu package only
CPU_PROVIDER = "CPUExecutionProvider"


def export_onnx(model_dir: str | Path | LoadedModel, path: str | Path) -> Path:
    """Write the model of `model_dir` as ONNX to `path`; returns `path`.

    The graph's input ``rgb`` is float32 N×H×W×3, RGB values 0–255, row 0 at the top, at the
    model's input size (model.json ``network.input_size`` = [W, H], also in the file's
    metadata); N is free. Its output ``pose`` is float32 N×3: x, y in m and θ in rad in
    (−π, π], SimTwo's world frame. Normalisation and the atan2 decoding are in the graph.
    """
    loaded = model_dir if isinstance(model_dir, LoadedModel) else load_model(model_dir, "cpu")
    if next(loaded.model.parameters()).device.type != "cpu":  # the graph is traced on the CPU
        loaded = load_model(loaded.folder, "cpu")
    w, h = loaded.input_size
    example = (torch.zeros(2, h, w, 3),)
    path = Path(path)
    # The exporter reports progress on stdout and mentions torchvision's missing operators in
    # its log: neither concerns this graph.
    logging.getLogger("torch.onnx").setLevel(logging.ERROR)
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings():
        # torch 2.13's exporter calls its own deprecated pytree API; nothing of ours to fix.
        warnings.filterwarnings("ignore", message=r".*LeafSpec.*", category=FutureWarning)
        program = torch.onnx.export(
            loaded.model,
            example,
            input_names=["rgb"],
            output_names=["pose"],
            dynamic_shapes={"rgb": {0: torch.export.Dim("batch")}},
            opset_version=OPSET,
            dynamo=True,
            verbose=False,
        )
    meta = {
        "simtwo_bridge.input_size": json.dumps([w, h]),
        "simtwo_bridge.network": json.dumps(loaded.info.network),
        "simtwo_bridge.scene_hash": str(loaded.info.trained_on.scene_hash),
        _WEIGHTS_KEY: file_sha256(loaded.folder / WEIGHTS),
    }
    program.model.metadata_props.update(meta)
    program.save(path)
    return path


def onnx_providers(
    spec: str | torch.device, available: Sequence[str], torch_cuda: bool | None
) -> list[str | tuple[str, dict[str, Any]]]:
    """onnxruntime's execution providers, best first, for ``--device`` `spec`
    (`estimator.device.device_spec`'s spelling), the providers this onnxruntime has
    (`available`, ``onnxruntime.get_available_providers()``) and whether PyTorch sees a CUDA
    device (`torch_cuda`; None for a CPU build of PyTorch, which cannot tell).

    ``cpu``: the CPU provider. ``cuda`` or ``cuda:N``: CUDA's (on device N), the CPU's behind
    it for any operator CUDA lacks; RuntimeError when this onnxruntime has no CUDA provider
    (the ``onnxruntime`` package; ``onnxruntime-gpu`` has it) or a CUDA build of PyTorch sees
    no device. ``auto``: CUDA's when onnxruntime has it, unless a CUDA build of PyTorch sees
    no device; with a CPU build of PyTorch, onnxruntime-gpu's presence is taken as the sign of
    a GPU (`onnx_session` falls back to the CPU when its CUDA provider cannot start).
    """
    spec = str(spec)
    if spec == "cpu":
        return [CPU_PROVIDER]
    has_cuda = CUDA_PROVIDER in available
    if spec == "auto":
        gpu = has_cuda and torch_cuda is not False
        return [CUDA_PROVIDER, CPU_PROVIDER] if gpu else [CPU_PROVIDER]
    if not spec.startswith("cuda"):
        raise ValueError(f"device {spec!r}: expected auto, cpu, cuda or cuda:N")
    if not has_cuda:
        raise RuntimeError(
            f"--device {spec}: this onnxruntime has no CUDA provider (it has "
            f"{', '.join(available) or 'none'}): install onnxruntime-gpu instead of onnxruntime "
            "(pip uninstall onnxruntime, then pip install onnxruntime-gpu), or pass "
            "--runtime torch"
        )
    if torch_cuda is False:
        raise RuntimeError(f"--device {spec}: PyTorch sees no CUDA device on this machine, "
                           "so onnxruntime has none to run on; pass --device cpu")  # fmt: skip
    _, _, index = spec.partition(":")
    cuda = (CUDA_PROVIDER, {"device_id": int(index)}) if index else CUDA_PROVIDER
    return [cuda, CPU_PROVIDER]


def _torch_cuda() -> bool | None:
    """Whether PyTorch sees a CUDA device; None for a CPU build, which cannot tell."""
    return None if torch.version.cuda is None else torch.cuda.is_available()


def onnx_session(
    loaded: LoadedModel, threads: int | None = None, device: str | torch.device = "auto"
) -> onnxruntime.InferenceSession:
    """An onnxruntime session of `loaded`'s whole graph (input and output as `export_onnx`
    writes them), with `threads` intra-op threads (default: onnxruntime's), on the execution
    providers `onnx_providers` picks for `device` (its ``get_providers()[0]`` says which runs).

    The graph is cached as model.onnx in the model directory and made again when the
    weights change; a model directory that cannot be written gets a temporary export
    (about 10 s on 2 cores) at every start. RuntimeError when `device` asks for CUDA and
    onnxruntime cannot run there.
    """
    import onnx
    import onnxruntime as ort

    providers = onnx_providers(device, ort.get_available_providers(), _torch_cuda())
    path = loaded.folder / ONNX_FILE
    want = file_sha256(loaded.folder / WEIGHTS)
    try:
        props = {p.key: p.value for p in onnx.load(path, load_external_data=False).metadata_props}
        fresh = props.get(_WEIGHTS_KEY) == want
    except Exception:  # missing, truncated or foreign: made again below
        fresh = False
    options = ort.SessionOptions()
    if threads:
        options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    source: str | bytes = str(path)
    if not fresh:
        try:
            tmp = path.with_name(f".{ONNX_FILE}.{os.getpid()}.tmp")  # one per process
            export_onnx(loaded, tmp)
            tmp.replace(path)
        except OSError as e:
            log.warning("%s: cannot cache the ONNX graph (%s); exporting to memory", path, e)
            with tempfile.TemporaryDirectory() as folder:
                source = export_onnx(loaded, Path(folder) / ONNX_FILE).read_bytes()
    return _start(source, options, providers, str(device))


def _start(
    source: str | bytes, options: Any, providers: list, spec: str
) -> onnxruntime.InferenceSession:
    """The session on `providers`; where CUDA's cannot start (no driver, no GPU), the CPU's
    for ``auto`` and a RuntimeError for an explicit CUDA device."""
    import onnxruntime as ort

    if providers == [CPU_PROVIDER]:
        return ort.InferenceSession(source, options, providers=providers)
    try:
        session = ort.InferenceSession(source, options, providers=providers)
        why = None if session.get_providers()[0] == CUDA_PROVIDER else "it fell back to the CPU"
    except Exception as e:  # onnxruntime's own exception types, none a RuntimeError
        session, why = None, f"{type(e).__name__}: {str(e).strip().splitlines()[0]}"
    if why is None:
        return session
    if spec != "auto":
        raise RuntimeError(f"--device {spec}: onnxruntime's CUDA provider did not start ({why}); "
                           "check the CUDA and cuDNN versions onnxruntime-gpu needs, or pass "
                           "--runtime torch")  # fmt: skip
    log.warning("onnxruntime's CUDA provider did not start (%s): running on the CPU", why)
    return session or ort.InferenceSession(source, options, providers=[CPU_PROVIDER])
