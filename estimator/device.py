"""Which PyTorch device the estimator runs on, and its mixed precision.

``--device`` takes ``auto`` (CUDA when PyTorch sees it, else the CPU), ``cpu``, ``cuda`` or
``cuda:N``. The spelling is checked when the command line is parsed (`device_spec`, torch-free
so that ``--help`` stays fast); whether the machine has that device is checked when a command
resolves it (`resolve_device`), as a run-time failure naming what PyTorch sees.

Mixed precision (`autocast`, `grad_scaler`): float16 with a gradient scaler on CUDA, where
its tensor cores make it about twice as fast; off on the CPU by default, where float16 is
slow. Asked for on the CPU it runs bfloat16, which needs no scaler: the same code path,
testable on a machine without a GPU.
"""

from __future__ import annotations

import argparse
import contextlib
import re
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

__all__ = [
    "DEVICE_CHOICES",
    "DEVICE_HELP",
    "autocast",
    "describe_device",
    "device_spec",
    "grad_scaler",
    "mixed_precision",
    "resolve_device",
]

DEVICE_CHOICES = "auto|cpu|cuda|cuda:N"
DEVICE_HELP = (
    "where PyTorch runs: auto (CUDA when PyTorch sees a GPU, else the CPU), cpu, cuda or "
    "cuda:N (default auto)"
)
_SPEC = re.compile(r"auto|cpu|cuda(:\d+)?")


def device_spec(text: str) -> str:
    """argparse type of ``--device``: the spelling, lower-cased; ArgumentTypeError otherwise."""
    spec = text.strip().lower()
    if not _SPEC.fullmatch(spec):
        raise argparse.ArgumentTypeError(f"expected one of {DEVICE_CHOICES}, got {text!r}")
    return spec


def resolve_device(spec: str | torch.device = "auto") -> torch.device:
    """The torch.device `spec` names (see `device_spec`); ``auto`` is ``cuda`` when
    ``torch.cuda.is_available()``, else ``cpu``.

    Raises RuntimeError when CUDA is asked for and PyTorch sees none (a CPU build of torch,
    no driver) or fewer devices than the index; ValueError for a spelling `device_spec`
    refuses.
    """
    import torch

    if isinstance(spec, torch.device):
        spec = str(spec)
    spec = device_spec(spec) if isinstance(spec, str) else spec
    if spec == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    device = torch.device(spec)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            build = "a CPU build" if torch.version.cuda is None else f"CUDA {torch.version.cuda}"
            raise RuntimeError(
                f"--device {spec}: PyTorch ({torch.__version__}, {build}) sees no CUDA device; "
                "see the README's 'GPU' section, or pass --device cpu"
            )
        count = torch.cuda.device_count()
        if device.index is not None and device.index >= count:
            raise RuntimeError(
                f"--device {spec}: PyTorch sees {count} CUDA device(s), cuda:0 to cuda:{count - 1}"
            )
    return device


def describe_device(device: torch.device) -> str:
    """A short name of `device` for progress lines: ``cpu (2 threads)``, ``cuda:0 (NVIDIA
    H100)``."""
    import torch

    if device.type == "cuda":
        index = device.index if device.index is not None else torch.cuda.current_device()
        return f"cuda:{index} ({torch.cuda.get_device_name(index)})"
    return f"{device.type} ({torch.get_num_threads()} threads)"


def mixed_precision(device: torch.device, enabled: bool | None = None) -> torch.dtype | None:
    """The autocast dtype on `device`: float16 on CUDA and None (full float32) on the CPU
    when `enabled` is None; bfloat16 on the CPU when True; None when False."""
    import torch

    if enabled is False:
        return None
    if device.type == "cuda":
        return torch.float16
    return torch.bfloat16 if enabled else None


def autocast(device: torch.device, dtype: torch.dtype | None) -> contextlib.AbstractContextManager:
    """``torch.autocast`` on `device` with `dtype` (`mixed_precision`'s); a no-op for None."""
    import torch

    if dtype is None:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=dtype)


def grad_scaler(device: torch.device, dtype: torch.dtype | None) -> torch.amp.GradScaler:
    """A gradient scaler for `dtype`: on for float16, whose small gradients underflow
    without it; a pass-through otherwise (float32, bfloat16)."""
    import torch

    return torch.amp.GradScaler(device.type, enabled=dtype == torch.float16)
