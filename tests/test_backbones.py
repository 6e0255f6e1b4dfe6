"""Backbones: weight layouts, strict loading, output sizes, preprocessing, ONNX export."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from estimator.model.backbones import (
    backbone_names,
    backbone_spec,
    build_backbone,
    feature_shape,
    preprocess,
    preprocess_lite0,
    preprocess_vgg16,
)
from estimator.model.lite0 import EfficientNetLite0, load_efficientnet_lite0, packaged_lite0_path
from estimator.model.state_dict import BackboneError
from estimator.model.vgg16 import VGG16Features, load_vgg16
from estimator.options import BACKBONE_NAMES

VGG16_CONVS = (0, 2, 5, 7, 10, 12, 14, 17, 19, 21, 24, 26, 28)


class NotATensor:
    """A pickled custom object: loading it must be refused, never executed."""

    def __init__(self) -> None:
        self.payload = "anything"


@pytest.fixture(scope="module")
def lite0() -> EfficientNetLite0:
    return load_efficientnet_lite0()


@pytest.fixture(scope="module")
def vgg16_state() -> dict[str, torch.Tensor]:
    """A torchvision vgg16 layout: random features plus classifier tensors of the right shapes.

    The classifier tensors are expanded views of one element: torch.save stores their one-element
    storage, so the file stays small while the shapes are torchvision's (classifier.0 is
    4096×25088).
    """
    torch.manual_seed(0)
    state = dict(VGG16Features().state_dict())
    for name, shape in {
        "classifier.0.weight": (4096, 25088),
        "classifier.0.bias": (4096,),
        "classifier.3.weight": (4096, 4096),
        "classifier.3.bias": (4096,),
        "classifier.6.weight": (1000, 4096),
        "classifier.6.bias": (1000,),
    }.items():
        state[name] = torch.zeros(1).expand(*shape)
    return state


@pytest.fixture(scope="module")
def vgg16_file(tmp_path_factory: pytest.TempPathFactory, vgg16_state) -> Path:
    path = tmp_path_factory.mktemp("vgg") / "vgg16.pth"
    torch.save(vgg16_state, path)
    return path


def _rgb(height: int, width: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


# --- EfficientNet-Lite0 -------------------------------------------------------------------------


def test_packaged_lite0_fills_every_tensor(lite0: EfficientNetLite0) -> None:
    stored = torch.load(packaged_lite0_path(), weights_only=True, map_location="cpu")
    assert len(stored) == 296
    own = lite0.state_dict()
    assert list(own) == list(stored)
    for name, tensor in stored.items():
        assert torch.equal(own[name], tensor), name
    assert not lite0.training


@pytest.mark.parametrize(("height", "width"), [(168, 224), (224, 224)])
def test_lite0_output_matches_feature_shape(lite0, height: int, width: int) -> None:
    x = preprocess_lite0(_rgb(height, width))
    with torch.no_grad():
        out = lite0(x)
    assert out.shape == (1, *feature_shape("efficientnet_lite0", height, width))
    assert out.min() >= 0 and out.max() <= 6  # ReLU6 output
    if (height, width) == (168, 224):
        assert out.shape == (1, 1280, 6, 7)
        with torch.no_grad():
            assert torch.equal(lite0(x), out)  # eval mode: deterministic


@pytest.mark.parametrize(("height", "width"), [(33, 47), (95, 130)])
def test_lite0_odd_sizes_round_up(lite0, height: int, width: int) -> None:
    with torch.no_grad():
        out = lite0(torch.zeros(1, 3, height, width))
    expected = (1280, -(-height // 32), -(-width // 32))
    assert feature_shape("efficientnet_lite0", height, width) == expected
    assert out.shape == (1, *expected)


def test_lite0_classify_uses_head(lite0) -> None:
    with torch.no_grad():
        logits = lite0.classify(preprocess_lite0(_rgb(32, 32)))
    assert logits.shape == (1, 1000)


def test_stem_uses_tensorflow_same_padding(lite0) -> None:
    # Even input, 3×3 stride 2: TF pads nothing on top/left and one pixel on bottom/right.
    x = torch.randn(1, 3, 16, 20)
    with torch.no_grad():
        expected = F.conv2d(F.pad(x, (0, 1, 0, 1)), lite0._conv_stem.weight, stride=2)
        assert torch.allclose(lite0._conv_stem(x), expected)
    # Odd input: symmetric.
    x = torch.randn(1, 3, 15, 21)
    with torch.no_grad():
        expected = F.conv2d(x, lite0._conv_stem.weight, stride=2, padding=1)
        assert torch.allclose(lite0._conv_stem(x), expected)


def test_trainable_tail(lite0) -> None:
    head = {id(p) for m in (lite0._conv_head, lite0._bn1) for p in m.parameters()}
    tail0 = lite0.trainable_tail(0)
    assert {id(p) for p in tail0} == head
    tail2 = {id(p) for p in lite0.trainable_tail(2)}
    blocks = {id(p) for b in lite0._blocks[14:] for p in b.parameters()}
    assert tail2 == head | blocks
    rest = {id(p) for m in (lite0._conv_stem, lite0._bn0, lite0._fc) for p in m.parameters()}
    everything = {id(p) for p in lite0.parameters()}
    assert {id(p) for p in lite0.trainable_tail(16)} == everything - rest
    with pytest.raises(ValueError, match="n_blocks"):
        lite0.trainable_tail(17)


def test_lite0_loader_is_strict(tmp_path: Path) -> None:
    stored = torch.load(packaged_lite0_path(), weights_only=True, map_location="cpu")
    missing = dict(stored)
    del missing["_blocks.3._bn1.running_var"]
    path = tmp_path / "missing.pth"
    torch.save(missing, path)
    with pytest.raises(BackboneError, match=r"missing\.pth.*_blocks\.3\._bn1\.running_var"):
        load_efficientnet_lite0(path)

    extra = dict(stored, **{"_blocks.0._se_reduce.weight": torch.zeros(8, 32, 1, 1)})
    torch.save(extra, path := tmp_path / "extra.pth")
    with pytest.raises(BackboneError, match=r"extra\.pth.*unexpected keys: _blocks\.0\._se_red"):
        load_efficientnet_lite0(path)

    wrong = dict(stored, **{"_fc.weight": torch.zeros(10, 1280)})
    torch.save(wrong, path := tmp_path / "wrong.pth")
    with pytest.raises(BackboneError, match=r"wrong\.pth.*_fc\.weight \(10, 1280\)"):
        load_efficientnet_lite0(path)


# torch 2.13's exporter calls its own deprecated pytree API (estimator.model.export filters it too).
@pytest.mark.filterwarnings("ignore:.*LeafSpec.*:FutureWarning")
def test_lite0_onnx_export_matches(lite0, tmp_path: Path) -> None:
    import onnxruntime  # a dependency: missing, it is a failure, not a skip

    x = preprocess_lite0(_rgb(48, 64, seed=3))
    path = tmp_path / "lite0.onnx"
    torch.onnx.export(lite0, (x,), path, input_names=["image"], verbose=False)
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (exported,) = session.run(None, {"image": x.numpy()})
    with torch.no_grad():
        reference = lite0(x).numpy()
    assert exported.shape == reference.shape == (1, 1280, 2, 2)
    np.testing.assert_allclose(exported, reference, atol=1e-4, rtol=0)


# --- VGG16 --------------------------------------------------------------------------------------


def test_vgg16_layout_is_torchvision() -> None:
    names = list(VGG16Features().state_dict())
    assert names == [f"features.{i}.{p}" for i in VGG16_CONVS for p in ("weight", "bias")]
    pools = [i for i, m in enumerate(VGG16Features().features) if isinstance(m, torch.nn.MaxPool2d)]
    assert pools == [4, 9, 16, 23, 30]


def test_vgg16_loads_torchvision_state_dict(vgg16_file: Path, vgg16_state) -> None:
    model = load_vgg16(vgg16_file)
    assert not model.training
    assert torch.equal(model.features[28].weight, vgg16_state["features.28.weight"])
    with torch.no_grad():
        out = model(preprocess_vgg16(_rgb(64, 96)))
    assert out.shape == (1, *feature_shape("vgg16", 64, 96)) == (1, 512, 2, 3)


def test_vgg16_loads_features_only(tmp_path: Path, vgg16_state) -> None:
    path = tmp_path / "features.pth"
    torch.save({k: v for k, v in vgg16_state.items() if k.startswith("features.")}, path)
    model = load_vgg16(path)
    for k, v in vgg16_state.items():
        if k.startswith("features."):
            assert torch.equal(model.state_dict()[k], v), k


@pytest.mark.parametrize(("height", "width"), [(32, 32), (70, 50), (168, 224)])
def test_vgg16_feature_shape_floors(height: int, width: int) -> None:
    assert feature_shape("vgg16", height, width) == (512, height // 32, width // 32)


def test_vgg16_forward_shape_at_odd_size() -> None:
    with torch.no_grad():
        out = VGG16Features().eval()(torch.zeros(1, 3, 70, 50))
    assert out.shape == (1, *feature_shape("vgg16", 70, 50)) == (1, 512, 2, 1)


def test_vgg16_missing_file_explains_where_weights_come_from(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "vgg16.pth"
    with pytest.raises(BackboneError, match="not on PyPI") as info:
        load_vgg16(path)
    assert str(path) in str(info.value) and "torchvision.models.vgg16" in str(info.value)


def test_vgg16_refuses_vgg16_bn(tmp_path: Path) -> None:
    state = {
        "features.0.weight": torch.zeros(64, 3, 3, 3),
        "features.0.bias": torch.zeros(64),
        "features.1.weight": torch.ones(64),
        "features.1.bias": torch.zeros(64),
        "features.1.running_mean": torch.zeros(64),
        "features.1.running_var": torch.ones(64),
        "features.1.num_batches_tracked": torch.tensor(0),
    }
    path = tmp_path / "vgg16_bn.pth"
    torch.save(state, path)
    with pytest.raises(BackboneError, match=r"vgg16_bn\.pth.*vgg16_bn state_dict"):
        load_vgg16(path)


def test_vgg16_refuses_other_depths_and_shapes(tmp_path: Path, vgg16_state) -> None:
    # vgg11's layout: convs at 0, 3, 6, 8, 11, 13, 16, 18.
    channels = [(3, 64), (64, 128), (128, 256), (256, 256), (256, 512)] + [(512, 512)] * 3
    vgg11 = {}
    for i, (cin, cout) in zip((0, 3, 6, 8, 11, 13, 16, 18), channels, strict=True):
        vgg11[f"features.{i}.weight"] = torch.zeros(1).expand(cout, cin, 3, 3)
        vgg11[f"features.{i}.bias"] = torch.zeros(cout)
    path = tmp_path / "vgg11.pth"
    torch.save(vgg11, path)
    with pytest.raises(BackboneError, match=r"vgg11\.pth.*missing keys.*unexpected keys"):
        load_vgg16(path)

    wrong = dict(vgg16_state, **{"features.0.weight": torch.zeros(64, 1, 3, 3)})
    torch.save(wrong, path := tmp_path / "gray.pth")
    with pytest.raises(BackboneError, match=r"gray\.pth.*features\.0\.weight \(64, 1, 3, 3\)"):
        load_vgg16(path)

    bad_head = dict(vgg16_state, **{"classifier.6.weight": torch.zeros(10, 4096)})
    torch.save(bad_head, path := tmp_path / "head.pth")
    with pytest.raises(BackboneError, match=r"head\.pth.*classifier\.6\.weight \(10, 4096\)"):
        load_vgg16(path)


def test_vgg16_refuses_unreadable_files(tmp_path: Path, vgg16_file: Path) -> None:
    truncated = tmp_path / "truncated.pth"
    truncated.write_bytes(vgg16_file.read_bytes()[:4096])
    garbage = tmp_path / "garbage.pth"
    garbage.write_bytes(b"definitely not a checkpoint\n" * 10)
    pickled = tmp_path / "object.pth"
    torch.save({"features.0.weight": NotATensor()}, pickled)
    for path in (truncated, garbage, pickled):
        with pytest.raises(BackboneError, match="not a readable state_dict") as info:
            load_vgg16(path)
        assert str(path) in str(info.value)
    with pytest.raises(BackboneError, match=r"safe loading refused it.*NotATensor"):
        load_vgg16(pickled)
    not_a_dict = tmp_path / "list.pth"
    torch.save([torch.zeros(3)], not_a_dict)
    with pytest.raises(BackboneError, match=r"list\.pth: holds a list"):
        load_vgg16(not_a_dict)


# --- preprocessing and registry -----------------------------------------------------------------


def test_preprocess_vgg16_is_keras_caffe() -> None:
    image = np.zeros((2, 3, 3), dtype=np.uint8)
    image[0, 1] = (10, 20, 30)  # R, G, B
    image[1, 2] = (255, 0, 0)  # pure red
    x = preprocess_vgg16(image)
    assert x.shape == (1, 3, 2, 3) and x.dtype == torch.float32
    # Channel 0 is blue, 1 green, 2 red; each minus Keras's BGR mean pixel.
    np.testing.assert_allclose(
        x[0, :, 0, 1].numpy(), [30 - 103.939, 20 - 116.779, 10 - 123.68], rtol=0, atol=1e-5
    )
    np.testing.assert_allclose(
        x[0, :, 1, 2].numpy(), [-103.939, -116.779, 255 - 123.68], rtol=0, atol=1e-5
    )
    np.testing.assert_allclose(
        x[0, :, 0, 0].numpy(), [-103.939, -116.779, -123.68], rtol=0, atol=1e-5
    )


def test_vgg16_torchvision_input_is_imagenet_mean_std() -> None:
    image = np.zeros((1, 1, 3), dtype=np.uint8)
    image[0, 0] = (255, 128, 0)
    x = preprocess("vgg16_torchvision", image)
    expected = [(1 - 0.485) / 0.229, (128 / 255 - 0.456) / 0.224, (0 - 0.406) / 0.225]
    np.testing.assert_allclose(x[0, :, 0, 0].numpy(), expected, rtol=1e-5)


def test_pose_model_normalises_as_preprocess_does() -> None:
    from estimator.model.heads import HeadSpec, TargetCoding
    from estimator.model.network import PoseHeads, PoseModel, Tail, Trunk

    rgb = np.random.default_rng(0).integers(0, 256, (2, 4, 5, 3), dtype=np.uint8)
    for name in backbone_names():
        heads = PoseHeads(Tail(None, 0), HeadSpec(), TargetCoding(), ("position",), (3, 1, 1), True)
        model = PoseModel(name, Trunk(torch.nn.Identity(), 0), heads)
        graph = model.preprocess(torch.from_numpy(rgb).float())
        np.testing.assert_allclose(graph.numpy(), preprocess(name, rgb).numpy(), rtol=1e-6)


def test_preprocess_lite0_and_batches() -> None:
    batch = np.stack([np.full((4, 5, 3), v, dtype=np.uint8) for v in (0, 127, 255)])
    x = preprocess_lite0(batch)
    assert x.shape == (3, 3, 4, 5) and x.dtype == torch.float32
    assert torch.allclose(x[:, :, 0, 0], torch.tensor([[-127 / 128], [0.0], [1.0]]).expand(3, 3))
    rgb = np.zeros((1, 1, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 127, 0)
    assert preprocess_lite0(rgb)[0, :, 0, 0].tolist() == [1.0, 0.0, -127 / 128]  # RGB order kept
    with pytest.raises(TypeError, match="uint8"):
        preprocess_lite0(batch.astype(np.float32))
    with pytest.raises(ValueError, match="RGB"):
        preprocess_lite0(np.zeros((4, 5), dtype=np.uint8))


def test_registry(vgg16_file: Path) -> None:
    assert set(backbone_names()) == {"efficientnet_lite0", "vgg16", "vgg16_torchvision"}
    assert backbone_names() == BACKBONE_NAMES  # the command line's choices
    assert backbone_spec("efficientnet_lite0").channels == 1280
    assert backbone_spec("vgg16").channels == 512
    assert backbone_spec("vgg16").preprocessing == "keras-vgg16-caffe"
    assert backbone_spec("efficientnet_lite0").preprocessing == "lite0-mean127-std128"
    image = _rgb(8, 8)
    assert torch.equal(preprocess("vgg16", image), preprocess_vgg16(image))
    assert torch.equal(preprocess("efficientnet_lite0", image), preprocess_lite0(image))
    assert isinstance(build_backbone("vgg16", vgg16_file), VGG16Features)
    assert isinstance(build_backbone("vgg16_torchvision", vgg16_file), VGG16Features)
    assert feature_shape("vgg16_torchvision", 224, 224) == (512, 7, 7)
    assert isinstance(build_backbone("efficientnet_lite0", None), EfficientNetLite0)
    with pytest.raises(BackboneError, match="not on PyPI"):
        build_backbone("vgg16", None)
    with pytest.raises(BackboneError, match="unknown backbone 'resnet50'"):
        feature_shape("resnet50", 224, 224)
    with pytest.raises(ValueError, match="at least 32"):
        feature_shape("vgg16", 16, 64)
