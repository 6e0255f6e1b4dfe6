"""Reading state_dict files without unpickling anything but tensors, and checking one against
a network before loading it, so that a wrong file is named with what does not fit."""

from __future__ import annotations

import pickle
import re
from collections.abc import Mapping
from pathlib import Path

import torch
from torch import nn


class BackboneError(ValueError):
    """A weights file that is missing, unreadable, or does not fit the architecture."""


def _load_failure(exc: Exception) -> str:
    """A one-line reason for a torch.load failure (torch's own text is long and advises
    loading with weights_only=False, which this module never does)."""
    text = str(exc)
    if isinstance(exc, pickle.UnpicklingError) and "Weights only load failed" in text:
        found = re.search(
            r"WeightsUnpickler error:\s*(.*?)(?: was not an allowed|\n\n|$)", text, re.S
        )
        detail = found.group(1).strip() if found else "refused"
        return (
            f"safe loading refused it ({detail}): it holds objects other than tensors, "
            "or is not a torch.save file"
        )
    first = text.strip().split("\n")[0].split(". ")[0] or "no detail"
    return f"corrupt or truncated ({type(exc).__name__}: {first})"


def read_state_dict(
    path: Path,
    hint: str = "",
    error: type[ValueError] = BackboneError,
    device: str | torch.device = "cpu",
) -> dict[str, torch.Tensor]:
    """Tensors of a state_dict file, read without unpickling arbitrary objects; `error`
    naming the file when it is missing (`hint` appended), unreadable or not a state_dict.

    The tensors are mapped onto `device` whatever device they were saved from, so a file
    written on a GPU machine reads on a CPU-only one and the reverse.
    """
    if not path.is_file():
        raise error(f"{path}: no such weights file{hint}")
    try:
        obj = torch.load(path, weights_only=True, map_location=device)
    except Exception as exc:
        # torch.load reports corrupt files and refused pickles with many exception types
        # (UnpicklingError, RuntimeError from the zip reader, EOFError, ...).
        raise error(
            f"{path}: not a readable state_dict file: {_load_failure(exc)}; expected a dict of "
            "tensors saved with torch.save(model.state_dict(), path)"
        ) from exc
    if not isinstance(obj, Mapping) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in obj.items()
    ):
        raise error(
            f"{path}: holds a {type(obj).__name__}, not a state_dict (a dict of name → tensor)"
        )
    return dict(obj)


def first_names(names: list[str], n: int = 5) -> str:
    """The first `n` of `names`, and how many there are when more."""
    shown = ", ".join(names[:n])
    return shown + (f", … ({len(names)} in all)" if len(names) > n else "")


def check_state_dict(
    path: Path, tensors: Mapping[str, torch.Tensor], model: nn.Module, what: str
) -> None:
    """Raise BackboneError unless `tensors` has exactly the model's names and shapes."""
    expected = model.state_dict()
    missing = [k for k in expected if k not in tensors]
    unexpected = [k for k in tensors if k not in expected]
    wrong = [
        f"{k} {tuple(tensors[k].shape)} (expected {tuple(v.shape)})"
        for k, v in expected.items()
        if k in tensors and tensors[k].shape != v.shape
    ]
    problems = []
    if missing:
        problems.append(f"missing keys: {first_names(missing)}")
    if unexpected:
        problems.append(f"unexpected keys: {first_names(unexpected)}")
    if wrong:
        problems.append(f"wrong shapes: {first_names(wrong, 3)}")
    if problems:
        raise BackboneError(f"{path}: does not fit {what}; " + "; ".join(problems))
