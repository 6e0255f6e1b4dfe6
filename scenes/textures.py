"""Texture images and SimTwo's object-linear texture mapping (spec §2.10)."""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np


def read_texture(path: Path) -> np.ndarray | None:
    """The texture at `path` as a read-only RGB uint8 array (row 0 = top of the file).

    Returns None when the file cannot be decoded as an image. Decoded images are cached
    by path, size and modification time, since the loader, the marker finder and the
    renderer all read the same files.
    """
    try:
        st = os.stat(path)
    except OSError:
        return None
    return _read(str(path), st.st_size, st.st_mtime_ns)


@lru_cache(maxsize=64)
def _read(path: str, size: int, mtime_ns: int) -> np.ndarray | None:
    bgr = cv2.imread(path, cv2.IMREAD_COLOR)
    if bgr is None:
        return None
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    rgb.setflags(write=False)
    return rgb


def texture_coords(x: np.ndarray, y: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """SimTwo's object-linear mapping: (s, t) of object points (x, y) in metres.

    s = scale·y + 0.5 runs along the image's columns, t = 0.5 - scale·x along its rows
    with t = 0 at the bottom row (GL convention); both repeat outside [0, 1].
    """
    return scale * np.asarray(y) + 0.5, 0.5 - scale * np.asarray(x)


def texel_coords(
    s: np.ndarray | float, t: np.ndarray | float, width: int, height: int
) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Image coordinates (column, row; OpenCV convention, row 0 = top) of texture (s, t)."""
    return s * width - 0.5, (1.0 - t) * height - 0.5


def sample_grid(image: np.ndarray, s: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bilinear samples of `image` on the grid of texture coordinates s (columns) × t (rows).

    s and t are 1-D; the result has shape (len(t), len(s), channels). Coordinates repeat
    outside [0, 1] (GL repeat).
    """
    h, w = image.shape[:2]
    u, v = texel_coords(np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64), w, h)
    u = np.mod(u, w).astype(np.float32)
    v = np.mod(v, h).astype(np.float32)
    map_u = np.broadcast_to(u[None, :], (len(v), len(u))).copy()
    map_v = np.broadcast_to(v[:, None], (len(v), len(u))).copy()
    return cv2.remap(image, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
