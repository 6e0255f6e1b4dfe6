"""Regression heads on a backbone's feature map, and the targets they regress.

A head maps a feature map (N, C, h, w) to one target: ``position`` (x, y) or ``orientation``
(θ as one number, the paper's way, or as (cos θ, sin θ), decoded with atan2 so that 359° and
1° are neighbours). Targets are scaled for training (`TargetCoding`) and decoded back to the
design's units (m, rad) by `decode`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from estimator.options import HEADS


@dataclass(frozen=True)
class HeadSpec:
    """How a head is built.

    kind: ``paper`` (flatten, then dense 4096-4096-1072 each followed by a `dropout` dropout,
    0.2 in the paper preset, then a linear output: the paper's Fig. 5), ``spatial`` (a 1×1
    convolution to `reduce` channels keeps the map's layout, then one hidden layer of
    `hidden`), ``pooled`` (global average pooling, then one hidden layer).

    skip: channels a spatial head also reduces the backbone's stride-16 map to (a 1×1
    convolution of its own), flattened beside the main map's before the hidden layer; 0 for
    none. The stride-16 map has 4× the cells of the last one, so the head sees where a marker
    lies to half the cell (`network.SKIP_TAIL_BLOCKS`).
    """

    kind: str = "spatial"
    reduce: int = 64
    hidden: int = 256
    dropout: float = 0.0  # the paper's head uses 0.2; on frozen features 0 measured better
    skip: int = 0

    def __post_init__(self) -> None:
        if self.kind not in HEADS:
            raise ValueError(f"head {self.kind!r}: expected one of {', '.join(HEADS)}")
        if not (isinstance(self.reduce, int) and isinstance(self.hidden, int)
                and self.reduce >= 1 and self.hidden >= 1):  # fmt: skip
            raise ValueError(f"head reduce {self.reduce!r}, hidden {self.hidden!r}: expected "
                             "whole numbers of at least 1")  # fmt: skip
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout {self.dropout}: expected a probability in [0, 1)")
        if not (isinstance(self.skip, int) and self.skip >= 0):
            raise ValueError(f"head skip {self.skip!r}: expected a whole number of 0 or more")
        if self.skip and self.kind != "spatial":
            raise ValueError(f"head skip {self.skip}: only the spatial head takes the "
                             f"stride-16 map, not {self.kind}")  # fmt: skip


@dataclass(frozen=True)
class TargetCoding:
    """How labels become training targets.

    Position targets are ((x, y) − position_center) · position_scale, per axis: the paper
    multiplies by 1000 (millimetres); the default standardises with the training part's mean
    and standard deviation (`standardized`), so the outputs are of order one on any field.
    angle: ``degrees`` (θ as one number in degrees, the paper's single output) or ``circle``
    ((cos θ, sin θ)).
    """

    position_scale: tuple[float, float] = (1000.0, 1000.0)
    angle: str = "circle"
    position_center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.angle not in ("degrees", "circle"):
            raise ValueError(f"angle coding {self.angle!r}: expected degrees or circle")
        # Lists from model.json become tuples, so codings compare and hash as values.
        object.__setattr__(self, "position_scale", tuple(map(float, self.position_scale)))
        object.__setattr__(self, "position_center", tuple(map(float, self.position_center)))
        if len(self.position_scale) != 2 or len(self.position_center) != 2:
            raise ValueError("position_scale and position_center need one value per axis")
        if min(self.position_scale) <= 0:
            raise ValueError(f"position_scale {self.position_scale}: expected values > 0")

    @classmethod
    def standardized(cls, xy: torch.Tensor | np.ndarray, angle: str = "circle") -> TargetCoding:
        """Centre and scale from positions (N, 2) in m: their mean and standard deviation."""
        xy = np.asarray(xy, dtype=np.float64)
        std = np.maximum(xy.std(axis=0), 1e-3)  # one spot only: a millimetre as the unit
        return cls(tuple(1.0 / std), angle, tuple(xy.mean(axis=0)))

    def outputs(self, target: str) -> int:
        """Number of network outputs for `target`."""
        if target == "position":
            return 2
        return 2 if self.angle == "circle" else 1

    def encode(self, target: str, poses: torch.Tensor) -> torch.Tensor:
        """Training targets from poses (N, 3) of (x m, y m, θ rad)."""
        if target == "position":
            center = poses.new_tensor(self.position_center)
            return (poses[:, :2] - center) * poses.new_tensor(self.position_scale)
        if self.angle == "circle":
            return torch.stack([torch.cos(poses[:, 2]), torch.sin(poses[:, 2])], dim=1)
        return torch.rad2deg(poses[:, 2:3])

    def decode(self, target: str, out: torch.Tensor) -> torch.Tensor:
        """Network outputs → (x, y) in m, or θ in rad wrapped to (−π, π] with shape (N,)."""
        if target == "position":
            return out / out.new_tensor(self.position_scale) + out.new_tensor(self.position_center)
        if self.angle == "circle":
            theta = torch.atan2(out[:, 1], out[:, 0])
        else:
            theta = torch.deg2rad(out[:, 0])
        # atan2 gives [−π, π]; the design's headings are (−π, π].
        theta = torch.remainder(theta + math.pi, 2 * math.pi) - math.pi
        return torch.where(theta <= -math.pi, theta + 2 * math.pi, theta)


def _reducer(channels: int, reduce: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(channels, reduce, kernel_size=1),
        nn.BatchNorm2d(reduce),
        nn.ReLU(inplace=True),
        nn.Flatten(),
    )


class SkipHead(nn.Module):
    """A spatial head fed two maps: the last one (`main`) and the stride-16 one (`side`),
    each reduced by its own 1×1 convolution, flattened and concatenated (main first) in
    front of the hidden layer (`mlp`)."""

    def __init__(self, main: nn.Sequential, side: nn.Sequential, mlp: nn.Sequential) -> None:
        super().__init__()
        self.main, self.side, self.mlp = main, side, mlp

    def forward(self, x: torch.Tensor, side: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.cat([self.main(x), self.side(side)], dim=1))


def build_head(
    spec: HeadSpec,
    in_shape: tuple[int, int, int],
    outputs: int,
    skip_shape: tuple[int, int, int] | None = None,
) -> nn.Module:
    """A head for feature maps of shape `in_shape` = (C, h, w) with `outputs` outputs; with
    `spec.skip`, a `SkipHead` also taking the stride-16 map of shape `skip_shape`."""
    c, h, w = in_shape
    if spec.kind == "paper":
        layers: list[nn.Module] = [nn.Flatten()]
        width = c * h * w
        for units in (4096, 4096, 1072):
            # ReLU as in VGG16's own dense layers: the paper names no activation for them.
            layers += [nn.Linear(width, units), nn.ReLU(inplace=True), nn.Dropout(spec.dropout)]
            width = units
        layers.append(nn.Linear(width, outputs))
        return nn.Sequential(*layers)
    if spec.kind == "spatial":
        width = spec.reduce * h * w
        if spec.skip:
            if skip_shape is None:
                raise ValueError("a head with skip needs the stride-16 map's shape")
            sc, sh, sw = skip_shape
            width += spec.skip * sh * sw
        mlp = [
            nn.Dropout(spec.dropout),
            nn.Linear(width, spec.hidden),
            nn.ReLU(inplace=True),
            nn.Dropout(spec.dropout),
            nn.Linear(spec.hidden, outputs),
        ]
        if spec.skip:
            return SkipHead(_reducer(c, spec.reduce), _reducer(sc, spec.skip), nn.Sequential(*mlp))
        # One Sequential, in the layer order model files without skip were saved in.
        return nn.Sequential(*_reducer(c, spec.reduce), *mlp)
    return nn.Sequential(
        nn.AdaptiveAvgPool2d(1),
        nn.Flatten(),
        nn.Linear(c, spec.hidden),
        nn.ReLU(inplace=True),
        nn.Dropout(spec.dropout),
        nn.Linear(spec.hidden, outputs),
    )


def widens(old: HeadSpec, new: HeadSpec) -> bool:
    """Whether `new` is `old` with more units (`widened_head` can grow one into the other):
    the same ``spatial`` or ``pooled`` kind, `reduce` (spatial) and `hidden` no smaller, one
    of them larger. Dropout, which has no weights, is not compared; heads with skip do not
    grow (`with_skip` adds one)."""
    if new.kind != old.kind or new.kind not in ("spatial", "pooled") or old.skip or new.skip:
        return False
    reduce_ok = new.kind == "pooled" or new.reduce >= old.reduce
    grows = new.hidden > old.hidden or (new.kind == "spatial" and new.reduce > old.reduce)
    return reduce_ok and new.hidden >= old.hidden and grows


@torch.no_grad()
def widened_head(
    head: nn.Sequential, old: HeadSpec, new: HeadSpec, in_shape: tuple[int, int, int]
) -> nn.Sequential:
    """A head of `new`'s width computing what `head` (built by `build_head(old, in_shape,
    ...)`) computes: its weights are copied, the added channels and hidden units start at
    PyTorch's default initialisation, and every weight from an added unit to a unit `head`
    had is zero. So a warm start may grow its head and training begins where the model was;
    the zeros are trained like every other weight."""
    if not widens(old, new):
        raise ValueError(f"head {new} is not a wider {old}")
    first, last = [m for m in head if isinstance(m, nn.Linear)]
    grown = build_head(new, in_shape, last.out_features)
    g_first, g_last = [m for m in grown if isinstance(m, nn.Linear)]
    h0 = old.hidden
    if old.kind == "spatial":
        r0, hw = old.reduce, in_shape[1] * in_shape[2]
        conv, bn = head[0], head[1]
        grown[0].weight[:r0] = conv.weight
        grown[0].bias[:r0] = conv.bias
        for name in ("weight", "bias", "running_mean", "running_var"):
            getattr(grown[1], name)[:r0] = getattr(bn, name)
        grown[1].num_batches_tracked.copy_(bn.num_batches_tracked)
        # Flattened (channel, pixel): the first layer's columns in blocks of h·w per channel.
        w = g_first.weight.view(new.hidden, new.reduce, hw)
        w[:h0, :r0] = first.weight.view(h0, r0, hw)
        w[:h0, r0:] = 0.0
    else:
        g_first.weight[:h0] = first.weight
    g_first.bias[:h0] = first.bias
    g_last.weight[:, :h0] = last.weight
    g_last.weight[:, h0:] = 0.0
    g_last.bias.copy_(last.bias)
    return grown


@torch.no_grad()
def with_skip(
    head: nn.Sequential,
    new: HeadSpec,
    in_shape: tuple[int, int, int],
    skip_shape: tuple[int, int, int],
) -> SkipHead:
    """`new`'s `SkipHead` computing what `head` (a spatial head of `new`'s size without skip)
    computes: its layers are copied, and the hidden layer's weights from the stride-16
    map's channels start at zero, so a warm start may add the map and training begins where
    the model was."""
    grown = build_head(new, in_shape, head[-1].out_features, skip_shape)
    assert isinstance(grown, SkipHead)
    old = [*grown.main, *grown.mlp]
    kinds = [type(m) for m in old], [type(m) for m in head]
    if kinds[0] != kinds[1]:
        raise ValueError(f"a head of {new} without skip does not match the model's")
    for mine, theirs in zip(old, head, strict=True):
        if mine is grown.mlp[1]:  # the hidden layer
            n = theirs.in_features  # main map columns first, then the stride-16 map's
            mine.weight[:, :n] = theirs.weight
            mine.weight[:, n:] = 0.0
            mine.bias.copy_(theirs.bias)
        else:
            mine.load_state_dict(theirs.state_dict())
    return grown


def head_spec_from_dict(d: dict) -> HeadSpec:
    """A HeadSpec from model.json; unknown fields are an error naming them."""
    unknown = set(d) - set(asdict(HeadSpec()))
    if unknown:
        raise ValueError(f"head: unknown fields {sorted(unknown)}")
    return HeadSpec(**d)
