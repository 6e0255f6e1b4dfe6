"""Perturbed copies of camera images, for robustness tests; deterministic given a seed.

Each perturbation takes an RGB uint8 image (H, W, 3) and a NumPy Generator and returns a new
image of the same shape. Strengths are in pixels of the image given (blur, occlusion) or in
8-bit intensity units (noise, brightness), so they mean the same at any resolution only where
stated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from scenes.camera import SIMTWO_WIDTH

# The grey of the field's parts and machines: what stands in front of a marker.
OCCLUDER_RGB = (128, 128, 128)


@dataclass(frozen=True)
class Perturbation:
    """A named image change: `apply(rgb, rng)` → perturbed copy."""

    name: str
    apply: Callable[[np.ndarray, np.random.Generator], np.ndarray]


def noise(sigma: float) -> Perturbation:
    """Gaussian pixel noise of standard deviation `sigma` (8-bit units), per channel."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return _clip(rgb + rng.normal(0.0, sigma, rgb.shape))

    return Perturbation(f"noise σ={sigma:g}", apply)


def blur(sigma_640: float) -> Perturbation:
    """Gaussian blur of standard deviation `sigma_640` px at SimTwo's 640-px width (scaled to
    the image's width: the same optical blur at any resolution)."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        s = sigma_640 * rgb.shape[1] / SIMTWO_WIDTH
        return cv2.GaussianBlur(rgb, (0, 0), sigmaX=s, sigmaY=s)

    return Perturbation(f"blur σ={sigma_640:g} px @640", apply)


def brightness(delta: float) -> Perturbation:
    """Every intensity shifted by `delta` (8-bit units)."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return _clip(rgb.astype(np.float64) + delta)

    return Perturbation(f"brightness {delta:+g}", apply)


def contrast(factor: float) -> Perturbation:
    """Intensities scaled by `factor` about mid-grey (128)."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return _clip((rgb.astype(np.float64) - 128.0) * factor + 128.0)

    return Perturbation(f"contrast ×{factor:g}", apply)


def jpeg(quality: int) -> Perturbation:
    """JPEG compression at `quality` (1–100), as SimTwo's UDP camera mode compresses frames
    (every shipped configuration sets 1; its ZeroMQ stream is lossless)."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        ok, data = cv2.imencode(".jpg", rgb[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
        if not ok:
            raise ValueError(f"JPEG quality {quality}: OpenCV could not encode")
        return np.ascontiguousarray(cv2.imdecode(data, cv2.IMREAD_COLOR)[:, :, ::-1])

    return Perturbation(f"JPEG q={quality}", apply)


def occlusion(fraction: float) -> Perturbation:
    """A grey box (a part in front of the camera) over `fraction` of the image's width and
    height, its position drawn from the generator; it stands on the image's lower half, where
    the floor markers are."""

    def apply(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        h, w = rgb.shape[:2]
        bw, bh = max(1, round(w * fraction)), max(1, round(h * fraction))
        x0 = int(rng.integers(0, w - bw + 1))
        y0 = int(rng.integers(max(0, h // 2 - bh // 2), h - bh + 1))
        out = rgb.copy()
        out[y0 : y0 + bh, x0 : x0 + bw] = OCCLUDER_RGB
        return out

    return Perturbation(f"occlusion {fraction:.0%}", apply)


def standard() -> list[Perturbation]:
    """The robustness suite of `simtwo-bridge compare`."""
    return [
        noise(5),
        noise(15),
        blur(1.0),
        blur(2.5),
        brightness(-60),
        brightness(60),
        contrast(0.5),
        contrast(1.5),
        jpeg(30),
        jpeg(10),
        jpeg(1),
        occlusion(0.25),
        occlusion(0.4),
    ]


def augment(rgb: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random mix of the suite's kinds of change, for training (`train --augment`): each of
    brightness (±50), contrast (×0.6–1.5), blur (σ up to 2 px at 640), noise (σ up to 12) and
    occlusion (10–35 % boxes) with probability 0.5, JPEG (quality 5–60) with 0.5, in an order
    a camera would apply them. Strengths stop short of the suite's strongest, which test
    what the network was not shown."""
    out = rgb
    if rng.random() < 0.5:
        out = occlusion(float(rng.uniform(0.1, 0.35))).apply(out, rng)
    if rng.random() < 0.5:
        out = blur(float(rng.uniform(0.3, 2.0))).apply(out, rng)
    if rng.random() < 0.5:
        out = brightness(float(rng.uniform(-50, 50))).apply(out, rng)
    if rng.random() < 0.5:
        out = contrast(float(rng.uniform(0.6, 1.5))).apply(out, rng)
    if rng.random() < 0.5:
        out = noise(float(rng.uniform(1, 12))).apply(out, rng)
    if rng.random() < 0.5:
        out = jpeg(int(rng.integers(5, 61))).apply(out, rng)
    return out


def perturb_all(images: list[np.ndarray], p: Perturbation, seed: int) -> list[np.ndarray]:
    """`p` applied to each image; image i draws from its own generator (seed, i), so a copy
    does not depend on which other images are perturbed with it."""
    return [p.apply(im, np.random.default_rng([seed, i])) for i, im in enumerate(images)]


def shifted_markers(
    corners: dict[int, np.ndarray], error_m: float, seed: int
) -> dict[int, np.ndarray]:
    """A marker map whose every marker is moved rigidly by an offset drawn uniformly from
    [−error_m, error_m] per axis within its own plane: the assumed marker poses' errors."""
    rng = np.random.default_rng(seed)
    out = {}
    for marker_id, c in sorted(corners.items()):
        c = np.asarray(c, dtype=float)
        u = (c[1] - c[0]) / np.linalg.norm(c[1] - c[0])
        v = (c[0] - c[3]) / np.linalg.norm(c[0] - c[3])
        du, dv = rng.uniform(-error_m, error_m, 2)
        out[marker_id] = c + du * u + dv * v
    return out


def _clip(a: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(a), 0, 255).astype(np.uint8)
