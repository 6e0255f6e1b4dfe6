"""The whole pose model as one ONNX file, for onnxruntime on the robot's own computer."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from estimator.files import file_sha256
from estimator.model.modeldir import WEIGHTS, LoadedModel, load_model

if TYPE_CHECKING:
    import onnxruntime

log = logging.getLogger(__name__)
OPSET = 18
ONNX_FILE = "model.onnx"  # in a model directory: the graph `onnx_session` runs, made on demand
_WEIGHTS_KEY = "simtwo_bridge.weights_sha256"


def export_onnx(model_dir: str | Path | LoadedModel, path: str | Path) -> Path:
    """Write the model of `model_dir` as ONNX to `path`; returns `path`.

    The graph's input ``rgb`` is float32 N×H×W×3, RGB values 0–255, row 0 at the top, at the
    model's input size (model.json ``network.input_size`` = [W, H], also in the file's
    metadata); N is free. Its output ``pose`` is float32 N×3: x, y in m and θ in rad in
    (−π, π], SimTwo's world frame. Normalisation and the atan2 decoding are in the graph.
    """
    loaded = model_dir if isinstance(model_dir, LoadedModel) else load_model(model_dir)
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


def onnx_session(loaded: LoadedModel, threads: int | None = None) -> onnxruntime.InferenceSession:
    """An onnxruntime session of `loaded`'s whole graph (input and output as `export_onnx`
    writes them), with `threads` intra-op threads (default: onnxruntime's).

    The graph is cached as model.onnx in the model directory and made again when the
    weights change; a model directory that cannot be written gets a temporary export
    (about 10 s on 2 cores) at every start.
    """
    import onnx
    import onnxruntime as ort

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
    if not fresh:
        try:
            tmp = path.with_name(f".{ONNX_FILE}.{os.getpid()}.tmp")  # one per process
            export_onnx(loaded, tmp)
            tmp.replace(path)
        except OSError as e:
            log.warning("%s: cannot cache the ONNX graph (%s); exporting to memory", path, e)
            with tempfile.TemporaryDirectory() as folder:
                data = export_onnx(loaded, Path(folder) / ONNX_FILE).read_bytes()
            return ort.InferenceSession(data, options, providers=["CPUExecutionProvider"])
    return ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
