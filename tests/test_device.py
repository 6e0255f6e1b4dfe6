"""Devices: ``--device``'s spelling and resolution, mixed precision, onnxruntime's providers,
model directories mapped onto the device that loads them, the torch runtime's float32 and
bfloat16 paths on the CPU, and ``serve --device``. What needs a GPU is simulated: PyTorch's
view of CUDA and onnxruntime's providers are patched where a test depends on them."""

from __future__ import annotations

import argparse
import io
import math
import re
import shutil
import socket
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

import scenes
from bridge.client import Client
from bridge.launch import start_server
from estimator.data.freespace import free_space
from estimator.device import (
    autocast,
    device_spec,
    grad_scaler,
    mixed_precision,
    resolve_device,
)
from estimator.model import export
from estimator.model.export import CPU_PROVIDER, CUDA_PROVIDER, onnx_providers
from estimator.model.inference import BUNDLED_MODEL, PoseEstimator
from estimator.model.modeldir import MODEL_JSON, SPLIT, WEIGHTS, load_model
from scenes import Pose2D
from simtwo_bridge.cli import main

CPU, CUDA = torch.device("cpu"), torch.device("cuda")
ORT_GPU = [CUDA_PROVIDER, CPU_PROVIDER]  # what onnxruntime-gpu lists
ORT_CPU = ["AzureExecutionProvider", CPU_PROVIDER]  # what the onnxruntime package lists


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """PyTorch on one thread: on cores other processes share, two OpenMP threads waiting on
    each other make bfloat16's convolutions (emulated on CPUs without it) 20–50× slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def no_cuda(monkeypatch):
    """PyTorch sees no CUDA device, whatever this machine has."""
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)


@pytest.fixture(scope="module")
def cpu_estimator() -> PoseEstimator:
    return PoseEstimator.load(BUNDLED_MODEL, device="cpu")


@pytest.fixture(scope="module")
def views(cpu_estimator: PoseEstimator) -> list[np.ndarray]:
    """12 renders at random free poses of the bundled field, as the model's training saw it."""
    scene = scenes.load(scenes.BUNDLED_SCENE)
    space = free_space(scene, scene.camera.robot)
    x0, y0, x1, y1 = space.bounds
    rng = np.random.default_rng(1)
    poses = []
    while len(poses) < 12:
        xy = rng.uniform((x0, y0), (x1, y1))
        if space.free(xy)[0]:
            poses.append(Pose2D(xy[0], xy[1], rng.uniform(-math.pi, math.pi)))
    w, h = cpu_estimator.input_size
    with scenes.World(scene, width=w, height=h, attitude=cpu_estimator.attitude,
                      supersample=cpu_estimator.supersample) as world:  # fmt: skip
        return [world.render(p) for p in poses]


# --- --device's spelling and resolution ----------------------------------------------------


@pytest.mark.parametrize(("text", "spec"), [("auto", "auto"), ("cpu", "cpu"), ("cuda", "cuda"),
                                            ("cuda:0", "cuda:0"), ("CUDA:12", "cuda:12"),
                                            (" Cpu ", "cpu")])  # fmt: skip
def test_device_spellings_are_accepted(text: str, spec: str) -> None:
    assert device_spec(text) == spec


@pytest.mark.parametrize("text", ["gpu", "cuda:", "cuda:-1", "cuda:x", "cuda0", "mps", "", "cpu:0"])
def test_other_device_spellings_are_refused(text: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError, match=re.escape("auto|cpu|cuda|cuda:N")):
        device_spec(text)


def test_a_misspelt_device_is_a_usage_error_naming_the_option(capsys) -> None:
    assert main(["serve", "--device", "gpu"]) == 2
    assert "argument --device: expected one of auto|cpu|cuda|cuda:N, got 'gpu'" in (
        capsys.readouterr().err
    )


def test_cpu_and_auto_resolve_without_a_gpu(no_cuda) -> None:
    assert resolve_device("cpu") == CPU
    assert resolve_device("auto") == CPU
    assert resolve_device(CPU) == CPU


def test_auto_takes_cuda_when_pytorch_sees_it(monkeypatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == CUDA


@pytest.mark.parametrize("spec", ["cuda", "cuda:3"])
def test_cuda_without_a_gpu_names_what_pytorch_is(no_cuda, spec: str) -> None:
    with pytest.raises(RuntimeError) as e:
        resolve_device(spec)
    text = str(e.value)
    assert text.startswith(f"--device {spec}: PyTorch ({torch.__version__}, ")
    assert "sees no CUDA device" in text and "README's 'GPU' section" in text


def test_a_cuda_index_beyond_the_devices_names_those_there_are(monkeypatch) -> None:
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    with pytest.raises(RuntimeError, match=r"sees 1 CUDA device\(s\), cuda:0 to cuda:0"):
        resolve_device("cuda:3")


# --- mixed precision -----------------------------------------------------------------------


@pytest.mark.parametrize(("device", "enabled", "dtype"), [
    (CPU, None, None), (CPU, False, None), (CPU, True, torch.bfloat16),
    (CUDA, None, torch.float16), (CUDA, True, torch.float16), (CUDA, False, None),
])  # fmt: skip
def test_mixed_precision_table(device, enabled, dtype) -> None:
    assert mixed_precision(device, enabled) == dtype


def test_autocast_and_scaler_on_the_cpu() -> None:
    a, b = torch.ones(4, 4), torch.ones(4, 4)
    with autocast(CPU, None):
        assert (a @ b).dtype == torch.float32
    with autocast(CPU, torch.bfloat16):
        assert (a @ b).dtype == torch.bfloat16
    assert not grad_scaler(CPU, torch.bfloat16).is_enabled()  # bfloat16 needs no scaling


# --- onnxruntime's providers ---------------------------------------------------------------


@pytest.mark.parametrize(("spec", "available", "torch_cuda", "providers"), [
    # cpu: the CPU, whatever is installed
    *[("cpu", av, tc, [CPU_PROVIDER]) for av in (ORT_GPU, ORT_CPU) for tc in (True, False, None)],
    # auto: CUDA's with onnxruntime-gpu, unless a CUDA build of PyTorch sees no device
    ("auto", ORT_GPU, True, ORT_GPU), ("auto", ORT_GPU, None, ORT_GPU),
    ("auto", ORT_GPU, False, [CPU_PROVIDER]),
    *[("auto", ORT_CPU, tc, [CPU_PROVIDER]) for tc in (True, False, None)],
    # cuda, cuda:N: CUDA's, on that device, with the CPU's behind it
    ("cuda", ORT_GPU, True, ORT_GPU), ("cuda", ORT_GPU, None, ORT_GPU),
    ("cuda:1", ORT_GPU, True, [(CUDA_PROVIDER, {"device_id": 1}), CPU_PROVIDER]),
    ("cuda:0", ORT_GPU, None, [(CUDA_PROVIDER, {"device_id": 0}), CPU_PROVIDER]),
    (torch.device("cuda", 2), ORT_GPU, True, [(CUDA_PROVIDER, {"device_id": 2}), CPU_PROVIDER]),
])  # fmt: skip
def test_onnx_providers(spec, available, torch_cuda, providers) -> None:
    assert onnx_providers(spec, available, torch_cuda) == providers


@pytest.mark.parametrize("spec", ["cuda", "cuda:1"])
@pytest.mark.parametrize("torch_cuda", [True, False, None])
def test_cuda_with_the_cpu_onnxruntime_says_to_install_onnxruntime_gpu(spec, torch_cuda) -> None:
    with pytest.raises(RuntimeError, match=r"install onnxruntime-gpu instead of onnxruntime.*"
                                           r"--runtime torch"):  # fmt: skip
        onnx_providers(spec, ORT_CPU, torch_cuda)


@pytest.mark.parametrize("spec", ["cuda", "cuda:1"])
def test_cuda_where_a_cuda_pytorch_sees_no_device_is_refused(spec) -> None:
    with pytest.raises(RuntimeError, match="PyTorch sees no CUDA device"):
        onnx_providers(spec, ORT_GPU, False)


def _identity_graph() -> bytes:
    import onnx
    from onnx import TensorProto, helper

    rgb, pose = (helper.make_tensor_value_info(n, TensorProto.FLOAT, [None, 3])
                 for n in ("rgb", "pose"))  # fmt: skip
    graph = helper.make_graph([helper.make_node("Identity", ["rgb"], ["pose"])], "g", [rgb], [pose])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)])
    onnx.checker.check_model(model)
    return model.SerializeToString()


def test_a_cuda_provider_that_does_not_start_falls_back_for_auto_only(caplog) -> None:
    """As onnxruntime-gpu does on a machine without a driver: the session runs on the CPU."""
    import onnxruntime as ort

    graph = _identity_graph()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # this onnxruntime's complaint about the absent provider
        session = export._start(graph, ort.SessionOptions(), ORT_GPU, "auto")
        assert session.get_providers() == [CPU_PROVIDER]
        assert "running on the CPU" in caplog.text
        with pytest.raises(RuntimeError, match="--device cuda: onnxruntime's CUDA provider did "
                                               "not start"):  # fmt: skip
            export._start(graph, ort.SessionOptions(), ORT_GPU, "cuda")


# --- model directories on any device --------------------------------------------------------


def _as_if_saved_on_cuda(path: Path) -> None:
    """Rewrite the torch.save file `path` so that its tensors say they were saved from
    cuda:0, as a file written on a GPU machine does (torch.load without map_location then
    fails on a machine without CUDA)."""
    src = zipfile.ZipFile(io.BytesIO(path.read_bytes()))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as dst:
        for info in src.infolist():
            data = src.read(info)
            if info.filename.endswith("/data.pkl"):
                # each storage's location, a pickled string: 'cpu' → 'cuda:0'
                assert b"X\x03\x00\x00\x00cpu" in data
                data = data.replace(b"X\x03\x00\x00\x00cpu", b"X\x06\x00\x00\x00cuda:0")
            dst.writestr(info.filename, data)
    path.write_bytes(out.getvalue())


def test_a_model_saved_on_a_gpu_loads_on_the_cpu(tmp_path: Path, no_cuda) -> None:
    folder = tmp_path / "from-gpu"
    folder.mkdir()
    for name in (WEIGHTS, MODEL_JSON, SPLIT):
        shutil.copy(BUNDLED_MODEL / name, folder / name)
    _as_if_saved_on_cuda(folder / WEIGHTS)
    with pytest.raises(RuntimeError, match="CUDA"):  # the file does name a GPU
        torch.load(folder / WEIGHTS, weights_only=True)
    loaded = load_model(folder, device="cpu")
    reference = load_model(BUNDLED_MODEL, device="cpu").model.state_dict()
    state = loaded.model.state_dict()
    assert {t.device for t in state.values()} == {CPU}
    assert state.keys() == reference.keys()
    assert all(torch.equal(state[k], reference[k]) for k in reference)
    with pytest.raises(RuntimeError, match="sees no CUDA device"):
        load_model(folder, device="cuda")


def test_load_model_maps_the_weights_onto_its_device(monkeypatch) -> None:
    seen = {}
    real = torch.load

    def load(f, *args, **kwargs):
        seen[Path(f).name] = kwargs.get("map_location")
        return real(f, *args, **kwargs)

    monkeypatch.setattr(torch, "load", load)
    loaded = load_model(BUNDLED_MODEL, device="cpu")
    assert seen[WEIGHTS] == CPU
    assert {p.device for p in loaded.model.parameters()} == {CPU}


# --- the torch runtime on the CPU -----------------------------------------------------------


def test_the_cpu_poses_are_the_network_s_own(cpu_estimator, views) -> None:
    """On the CPU without mixed precision, exactly what the network gives its input."""
    assert cpu_estimator.device == CPU and cpu_estimator.dtype is None
    assert cpu_estimator.runs_on.startswith("torch on cpu (")
    batch = torch.from_numpy(np.stack([cpu_estimator.prepare(v) for v in views[:4]]))
    with torch.inference_mode():
        direct = cpu_estimator.model(batch).double().numpy()
    assert np.array_equal(cpu_estimator.predict_batch(views[:4]), direct)
    auto = PoseEstimator.load(BUNDLED_MODEL)  # auto: the CPU here, the same poses
    if auto.device == CPU:
        assert np.array_equal(auto.predict_batch(views[:4]), direct)


def test_bfloat16_autocast_on_the_cpu_stays_within_the_model_s_own_error(
    cpu_estimator, views
) -> None:
    """The trunk in bfloat16 (8 significant bits: each layer rounds at about 0.2 %), the heads
    in float32. Measured on these 12 views: the poses move by a median of 1.1 mm and 0.3°, at
    most 11 mm and 3.1° (on 24 such views the model's own median error was 3–6 mm and 0.5°).
    Asserted: a median under 6 mm and 1° (the model's off-grid MAE, 6.3 mm and 0.82°:
    bfloat16 costs no more than the model's own error, with room for another CPU's rounding)
    and no pose more than 5 cm or 10° off (4× the worst view's); and not identical, so the
    trunk did run in bfloat16."""
    bf16 = PoseEstimator.load(BUNDLED_MODEL, device="cpu", amp=True)
    assert bf16.dtype == torch.bfloat16 and "bfloat16 autocast" in bf16.runs_on
    full, half = cpu_estimator.predict_batch(views), bf16.predict_batch(views)
    assert half.dtype == np.float64 and np.isfinite(half).all()
    d = np.abs(half - full)
    d[:, 2] = np.abs(np.remainder(half[:, 2] - full[:, 2] + np.pi, 2 * np.pi) - np.pi)
    assert d.any()
    assert np.median(d[:, :2]) < 0.006 and math.degrees(np.median(d[:, 2])) < 1.0
    assert d[:, :2].max() < 0.05 and math.degrees(d[:, 2].max()) < 10.0


# --- serve --device -------------------------------------------------------------------------


@pytest.fixture
def busy_udp():
    """A UDP port already taken: a server that tried to bind it would fail saying so."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        yield f"127.0.0.1:{s.getsockname()[1]}"


def test_serve_on_a_missing_gpu_fails_before_binding_torch(no_cuda, busy_udp, capsys) -> None:
    assert main(["serve", "--runtime", "torch", "--device", "cuda", "--udp", busy_udp]) == 1
    err = capsys.readouterr().err
    assert "simtwo-bridge: error: --device cuda: PyTorch" in err and "sees no CUDA" in err
    assert "cannot listen" not in err


def test_serve_on_a_missing_gpu_fails_before_binding_onnx(monkeypatch, busy_udp, capsys) -> None:
    import onnxruntime

    monkeypatch.setattr(onnxruntime, "get_available_providers", lambda: list(ORT_CPU))
    assert main(["serve", "--device", "cuda:0", "--udp", busy_udp]) == 1
    err = capsys.readouterr().err
    assert "simtwo-bridge: error: --device cuda:0: this onnxruntime has no CUDA provider" in err
    assert "install onnxruntime-gpu" in err and "cannot listen" not in err


def test_serve_on_the_cpu_answers_and_says_where_it_runs(
    tmp_path: Path, cpu_estimator: PoseEstimator
) -> None:
    args = ["--runtime", "torch", "--device", "cpu", "--threads", "1", "--udp", "127.0.0.1:0"]
    proc = start_server(args, tmp_path / "stderr.txt")
    try:
        assert "(224×168, torch on cpu (" in proc.lines[0]
        pose = Pose2D(0.3, -0.2, 1.0)
        with Client(f"udp://{proc.udp[0]}:{proc.udp[1]}", timeout=30) as client:
            reply = client.query((pose.x, pose.y, pose.theta))
    finally:
        status, log = proc.stop()
    assert status == 0 and "Traceback" not in log, log
    w, h = cpu_estimator.input_size
    with scenes.World(scenes.load(scenes.BUNDLED_SCENE), width=w, height=h,
                      attitude=cpu_estimator.attitude,
                      supersample=cpu_estimator.supersample) as world:  # fmt: skip
        expected = cpu_estimator.predict(world.render(pose))
    assert reply.ok
    assert (reply.x, reply.y, reply.theta) == pytest.approx(
        (expected.x, expected.y, expected.theta), abs=1e-4
    )
