"""VGG16's convolutional part in plain PyTorch, named as torchvision's `vgg16`.

Its ImageNet weights are not on PyPI: `load_vgg16` reads a user-supplied state_dict in
torchvision's `vgg16` key layout.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from estimator.model.state_dict import BackboneError, check_state_dict, first_names, read_state_dict

# torchvision's "D" configuration: channels of each 3×3 conv, "M" for a 2×2 max-pool.
_VGG16_CFG: tuple[int | str, ...] = (
    64, 64, "M", 128, 128, "M", 256, 256, 256, "M", 512, 512, 512, "M", 512, 512, 512, "M",
)  # fmt: skip
# torchvision vgg16 classifier tensors (dropped on load: the paper removes the dense layers).
_VGG16_CLASSIFIER_SHAPES: dict[str, tuple[int, ...]] = {
    "classifier.0.weight": (4096, 512 * 7 * 7),
    "classifier.0.bias": (4096,),
    "classifier.3.weight": (4096, 4096),
    "classifier.3.bias": (4096,),
    "classifier.6.weight": (1000, 4096),
    "classifier.6.bias": (1000,),
}


class VGG16Features(nn.Module):
    """VGG16's 13 convolutions with ReLU and its 5 max-pools, named as torchvision's `features`.

    Input: N×3×H×W float32 from `backbones.preprocess_vgg16`. Output: the last pool,
    N×512×floor(H/32)×floor(W/32) (224 wide × 168 high gives 512×5×7). Randomly initialised;
    use `load_vgg16`.
    """

    def __init__(self) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        channels = 3
        for item in _VGG16_CFG:
            if item == "M":
                layers.append(nn.MaxPool2d(kernel_size=2, stride=2))
            else:
                assert isinstance(item, int)
                layers += [nn.Conv2d(channels, item, 3, padding=1), nn.ReLU(inplace=True)]
                channels = item
        self.features = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """N×3×H×W → N×512×floor(H/32)×floor(W/32)."""
        return self.features(x)


VGG16_MISSING_HINT = (
    ". VGG16 ImageNet weights are not on PyPI: pass --weights FILE, a state_dict in "
    "torchvision's vgg16 layout. The paper's weights are Keras' (Caffe's): converted to that "
    "layout they go with the backbone vgg16. torchvision's own, saved on a machine that has "
    'torchvision with torch.save(torchvision.models.vgg16(weights="IMAGENET1K_V1").state_dict(), '
    '"vgg16.pth"), go with --backbone vgg16_torchvision, which normalises the input their way'
)


def load_vgg16(path: str | Path) -> VGG16Features:
    """VGG16's convolutional part with weights from a torchvision-layout state_dict, eval mode.

    Accepts torchvision's `vgg16` state_dict (`features.*` and `classifier.*`; the classifier is
    checked against torchvision's shapes and dropped) or one with `features.*` only. Refuses,
    with BackboneError naming the file: a missing or unreadable file, a `vgg16_bn` layout,
    another VGG depth, or any other key or shape that does not fit.
    """
    file = Path(path)
    tensors = read_state_dict(file, hint=VGG16_MISSING_HINT)
    if any(k.endswith(("running_mean", "running_var", "num_batches_tracked")) for k in tensors):
        raise BackboneError(
            f"{file}: has batch-norm tensors: this is a vgg16_bn state_dict; "
            "VGG16 without batch norm (torchvision's vgg16) is expected"
        )
    classifier = {k: v for k, v in tensors.items() if k.startswith("classifier.")}
    bad = [
        f"{k} {tuple(v.shape)}"
        for k, v in classifier.items()
        if _VGG16_CLASSIFIER_SHAPES.get(k) != tuple(v.shape)
    ]
    if bad:
        raise BackboneError(
            f"{file}: classifier tensors do not match torchvision's vgg16: {first_names(bad, 3)}"
        )
    features = {k: v for k, v in tensors.items() if k not in classifier}
    model = VGG16Features()
    check_state_dict(
        file, features, model, "torchvision's vgg16 layout (not vgg11/13/19 or vgg16_bn)"
    )
    model.load_state_dict(features, strict=True)
    return model.eval()


def vgg16_feature_size(height: int, width: int) -> tuple[int, int]:
    """(h, w) of VGG16's feature map for a `height`×`width` pixel input."""
    h, w = height, width
    # 3×3 convs with padding 1 keep the size; each 2×2 pool floors it by half.
    for _ in range(_VGG16_CFG.count("M")):
        h, w = h // 2, w // 2
    if h < 1 or w < 1:
        raise ValueError(f"vgg16 needs at least 32×32 pixels, got {height}×{width}")
    return h, w
