"""A dataset's stored images, read as the estimators take them."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from estimator.data.dataset import DatasetError


def load_image(path: Path, size: tuple[int, int] | None = None) -> np.ndarray:
    """An RGB uint8 (H, W, 3) image from a file, resized to `size` = (width, height) if given.

    Resizing uses area averaging, which is what shrinking a camera frame calls for.
    """
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)  # None for a missing or broken file
    if bgr is None:
        raise DatasetError(f"{path}: not a readable image")
    if size is not None and (bgr.shape[1], bgr.shape[0]) != tuple(size):
        bgr = cv2.resize(bgr, tuple(size), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
