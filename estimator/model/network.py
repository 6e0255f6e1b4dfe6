"""The pose network: a frozen backbone trunk, an optional trainable tail, and the heads.

The trunk is the part of the backbone that never trains; its output is what the feature
cache stores. The tail (the last backbone blocks, for ``--finetune``) and the heads train on
cached trunk features. At inference one trunk pass serves every head.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from estimator.model.backbones import backbone_spec
from estimator.model.heads import HeadSpec, TargetCoding, build_head, widened_head, with_skip
from estimator.model.lite0 import EfficientNetLite0

# EfficientNet-Lite0's last 5 blocks follow its stride-16 map (the 112-channel stage's
# output): a head with skip needs a trunk that ends there, so the tail holds those blocks,
# trained or not.
SKIP_TAIL_BLOCKS = 5


class Trunk(nn.Module):
    """The frozen front of a backbone: preprocessed N×3×H×W → the features the cache holds.

    `tail_blocks` > 0 stops before the last that many EfficientNet blocks (and the head conv);
    0 runs the whole backbone.
    """

    def __init__(self, backbone: nn.Module, tail_blocks: int) -> None:
        super().__init__()
        self.backbone = backbone
        self.tail_blocks = tail_blocks
        if tail_blocks and not isinstance(backbone, EfficientNetLite0):
            raise ValueError("fine-tuning is available for efficientnet_lite0 only")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b = self.backbone
        if self.tail_blocks == 0:
            return b(x)
        assert isinstance(b, EfficientNetLite0)
        x = F.relu6(b._bn0(b._conv_stem(x)))
        for block in b._blocks[: len(b._blocks) - self.tail_blocks]:
            x = block(x)
        return x


class Tail(nn.Module):
    """The trainable end of an EfficientNet-Lite0: its last blocks and head conv (or nothing)."""

    def __init__(self, backbone: nn.Module | None, tail_blocks: int) -> None:
        super().__init__()
        self.tail_blocks = tail_blocks
        if tail_blocks:
            assert isinstance(backbone, EfficientNetLite0)
            n = len(backbone._blocks)
            self.blocks = nn.ModuleList(backbone._blocks[n - tail_blocks :])
            self.conv_head = backbone._conv_head
            self.bn = backbone._bn1

    def deepened(self, backbone: nn.Module, tail_blocks: int) -> Tail:
        """A tail of `tail_blocks` (more than this one's): `backbone`'s blocks in front of this
        tail's own blocks and head conv, which keep their weights. The added blocks compute
        what the trunk computed for this tail before, so the output is unchanged."""
        assert tail_blocks > self.tail_blocks
        tail = Tail(backbone, tail_blocks)
        if self.tail_blocks:  # (without blocks, the head conv was the backbone's too)
            added = list(tail.blocks)[: tail_blocks - self.tail_blocks]
            tail.blocks = nn.ModuleList([*added, *self.blocks])
            tail.conv_head, tail.bn = self.conv_head, self.bn
        return tail

    def forward(self, x: torch.Tensor, last: int | None = None) -> torch.Tensor:
        """The tail's output; with `last`, `x` is the input of its last `last` blocks (what
        the blocks in front of them give, computed beforehand), so only those run, and with
        0 `x` is the output already."""
        if not self.tail_blocks or last == 0:
            return x
        blocks = list(self.blocks)
        for block in blocks if last is None else blocks[len(blocks) - last :]:
            x = block(x)
        return F.relu6(self.bn(self.conv_head(x)))


class PoseHeads(nn.Module):
    """Tail plus heads: trunk features → decoded targets.

    `joint` gives one head whose outputs are the position's then the orientation's; otherwise
    one head per target (the paper's two separate models). With `head.skip` the heads also
    take the trunk features themselves, then the stride-16 map of shape `skip_shape`.
    """

    def __init__(
        self,
        tail: Tail,
        head: HeadSpec,
        coding: TargetCoding,
        targets: tuple[str, ...],
        feature_shape: tuple[int, int, int],
        joint: bool,
        skip_shape: tuple[int, int, int] | None = None,
    ) -> None:
        super().__init__()
        if head.skip and tail.tail_blocks != SKIP_TAIL_BLOCKS:
            raise ValueError(f"a head with skip takes the stride-16 map, which the trunk gives "
                             f"with a tail of {SKIP_TAIL_BLOCKS} blocks, not "
                             f"{tail.tail_blocks}")  # fmt: skip
        self.tail = tail
        self.coding = coding
        self.targets = targets
        self.joint = joint
        self.feature_shape = tuple(feature_shape)
        self.skip_shape = tuple(skip_shape) if head.skip and skip_shape else None
        self.widths = [coding.outputs(t) for t in targets]
        names = ["joint"] if joint else list(targets)
        widths = [sum(self.widths)] if joint else self.widths
        self.heads = nn.ModuleDict({n: build_head(head, feature_shape, w, self.skip_shape)
                                    for n, w in zip(names, widths, strict=True)})  # fmt: skip

    def widen(self, old: HeadSpec, new: HeadSpec) -> None:
        """Grow every head from `old` (the spec it was built with) to `new`, keeping what it
        computes (`widened_head`)."""
        for name, head in self.heads.items():
            self.heads[name] = widened_head(head, old, new, self.feature_shape)

    def add_skip(self, new: HeadSpec, skip_shape: tuple[int, int, int]) -> None:
        """Give every head `new`'s skip, keeping what it computes (`with_skip`); the tail must
        already end at the stride-16 map (`Tail.deepened` to `SKIP_TAIL_BLOCKS`)."""
        if self.tail.tail_blocks != SKIP_TAIL_BLOCKS:
            raise ValueError(f"skip needs a tail of {SKIP_TAIL_BLOCKS} blocks, not "
                             f"{self.tail.tail_blocks}")  # fmt: skip
        for name, head in self.heads.items():
            self.heads[name] = with_skip(head, new, self.feature_shape, skip_shape)
        self.skip_shape = tuple(skip_shape)

    def raw(
        self,
        features: torch.Tensor,
        only: str | None = None,
        tail_input: tuple[int, torch.Tensor] | None = None,
    ) -> dict[str, torch.Tensor]:
        """Coded outputs per target (training units), from trunk features.

        `tail_input` = (k, x): `x` is the input of the tail's last k blocks, computed
        beforehand (training caches it), so the frozen blocks in front of them do not run;
        the heads still take `features` beside the tail's output.
        """
        f = self.tail(features) if tail_input is None else self.tail(tail_input[1], tail_input[0])
        side = (features,) if self.skip_shape else ()
        if self.joint:
            parts = torch.split(self.heads["joint"](f, *side), self.widths, dim=1)
            return dict(zip(self.targets, parts, strict=True))
        targets = self.targets if only is None else (only,)
        return {t: self.heads[t](f, *side) for t in targets}

    def forward(
        self, features: torch.Tensor, tail_input: tuple[int, torch.Tensor] | None = None
    ) -> torch.Tensor:
        """Trunk features → (N, 3) poses (x m, y m, θ rad); absent targets are NaN.
        `tail_input` as for `raw`."""
        out = self.raw(features, tail_input=tail_input)
        n = features.shape[0]
        pose = torch.full((n, 3), math.nan, dtype=features.dtype, device=features.device)
        if "position" in out:
            pose[:, :2] = self.coding.decode("position", out["position"])
        if "orientation" in out:
            pose[:, 2] = self.coding.decode("orientation", out["orientation"])
        return pose


class PoseModel(nn.Module):
    """The whole pose model: RGB values → pose, for inference and ONNX export.

    Input: float32 N×H×W×3, RGB in [0, 255], row 0 at the top (the design's image convention,
    as floats). Output: float32 N×3, (x m, y m, θ rad in (−π, π]) in SimTwo's world frame.
    """

    def __init__(self, backbone_name: str, trunk: Trunk, heads: PoseHeads) -> None:
        super().__init__()
        # the normalisation of backbones.preprocess, as graph ops
        spec = backbone_spec(backbone_name)
        self.register_buffer("order", torch.tensor(spec.order), persistent=False)
        self.register_buffer("mean", torch.tensor(spec.mean).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(spec.std).view(1, 3, 1, 1), persistent=False)
        self.trunk = trunk
        self.heads = heads

    def preprocess(self, rgb: torch.Tensor) -> torch.Tensor:
        """N×H×W×3 RGB floats → the backbone's N×3×H×W input."""
        # Contiguous NCHW: convolutions on the permuted view run several times slower.
        x = rgb.permute(0, 3, 1, 2)[:, self.order].contiguous()
        return (x - self.mean) / self.std

    def forward(self, rgb: torch.Tensor) -> torch.Tensor:
        return self.heads(self.trunk(self.preprocess(rgb)))


def frozen(module: nn.Module) -> nn.Module:
    """`module` with gradients off and in eval mode (batch norms keep ImageNet statistics)."""
    for p in module.parameters():
        p.requires_grad_(False)
    return module.eval()
