"""Splitting the usable images into train, validation and test parts: at random by the
configured fractions, or around the parts a warm start's model held out."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def split_indices(
    n: int, fractions: tuple[float, float, float], seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random split of range(n) into train, validation and test parts by `fractions`."""
    order = np.random.default_rng(seed).permutation(n)
    n_val = max(1, round(n * fractions[1]))
    n_test = max(1, round(n * fractions[2]))
    n_train = n - n_val - n_test
    if n_train < 1:
        raise ValueError(f"{n} images cannot be split {fractions}")
    return order[:n_train], order[n_train : n_train + n_val], order[n_train + n_val :]


@dataclass(frozen=True)
class HeldParts:
    """The parts of a dataset a warm start keeps from its model's split.json, as masks over
    the dataset's usable images: those it was tested on, and those it was validated on
    (None where its split.json does not say)."""

    test: np.ndarray
    validation: np.ndarray | None


def split_around(
    held: HeldParts, fractions: tuple[float, float, float], seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Train and validation parts of the images outside `held.test`: the validation part is
    `held.validation` where it is known, else drawn at random in the proportion of
    `fractions`; the test part is `held.test`."""
    test = np.flatnonzero(held.test)
    if held.validation is not None:
        return np.flatnonzero(~held.test & ~held.validation), np.flatnonzero(held.validation), test
    rest = np.flatnonzero(~held.test)
    order = rest[np.random.default_rng(seed).permutation(len(rest))]
    n_val = max(1, round(len(rest) * fractions[1] / (fractions[0] + fractions[1])))
    if len(rest) - n_val < 1:
        raise ValueError(f"{len(rest)} images outside the test part cannot be split {fractions}")
    return order[n_val:], order[:n_val], test
