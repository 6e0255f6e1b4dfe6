"""The whole pose model as one ONNX file, for onnxruntime on the robot's own computer."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import warnings
from pathlib import Path

import torch

from estimator.modeldir import load_model

OPSET = 18


def export_onnx(model_dir: str | Path, path: str | Path) -> Path:
    """Write the model of `model_dir` as ONNX to `path`; returns `path`.

    The graph's input ``rgb`` is float32 N×H×W×3, RGB values 0–255, row 0 at the top, at the
    model's input size (model.json ``network.input_size`` = [W, H], also in the file's
    metadata); N is free. Its output ``pose`` is float32 N×3: x, y in m and θ in rad in
    (−π, π], SimTwo's world frame. Normalisation and the atan2 decoding are in the graph.
    """
    loaded = load_model(model_dir)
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
        "simtwo_bridge.network": json.dumps(loaded.info["network"]),
        "simtwo_bridge.scene_hash": str(loaded.info.get("dataset", {}).get("scene_hash")),
    }
    program.model.metadata_props.update(meta)
    program.save(path)
    return path
