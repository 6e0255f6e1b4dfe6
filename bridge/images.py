"""Camera images on the wire: SimTwo's raw ZMQ frames, PNG, JPEG and raw RGB.

Everything here converts to and from the project's image convention (RGB uint8, (H, W, 3),
row 0 at the top). SimTwo's ZMQ camera frames (spec §3.6) are 640×480 pixels of 4 bytes in
B, G, R, A order with the **bottom** row first; alpha is meaningless.
"""

from __future__ import annotations

import io
import warnings

import cv2
import numpy as np
from PIL import Image

from bridge.textproto import ProtocolError
from estimator.estimate import as_rgb
from scenes.camera import SIMTWO_HEIGHT, SIMTWO_WIDTH

FORMATS = ("png", "jpeg", "rgb24", "simtwo-bgra")
MAX_SIDE = 4096  # pixels: larger images are refused before they are decoded
_PIL_FORMATS = {"png": "PNG", "jpeg": "JPEG"}


def simtwo_frame_to_rgb(
    data: bytes, width: int = SIMTWO_WIDTH, height: int = SIMTWO_HEIGHT
) -> np.ndarray:
    """An upright RGB image from one SimTwo camera frame (BGRA, bottom row first)."""
    if len(data) != width * height * 4:
        raise ProtocolError(
            f"a SimTwo camera frame of {width}×{height} has {width * height * 4} bytes, "
            f"this one {len(data)}"
        )
    bgra = np.frombuffer(data, np.uint8).reshape(height, width, 4)
    return np.ascontiguousarray(bgra[::-1, :, 2::-1])


def rgb_to_simtwo_frame(rgb: np.ndarray) -> bytes:
    """The bytes SimTwo would send for this upright RGB image (alpha 255)."""
    rgb = as_rgb(rgb)
    bgra = np.empty((*rgb.shape[:2], 4), np.uint8)
    bgra[..., :3] = rgb[::-1, :, ::-1]
    bgra[..., 3] = 255
    return bgra.tobytes()


def encode_image(rgb: np.ndarray, fmt: str, quality: int = 90) -> bytes:
    """`rgb` in wire format `fmt` (one of FORMATS); `quality` is JPEG's, 1–100."""
    rgb = as_rgb(rgb)
    if fmt == "rgb24":
        return np.ascontiguousarray(rgb).tobytes()
    if fmt == "simtwo-bgra":
        return rgb_to_simtwo_frame(rgb)
    if fmt in ("png", "jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if fmt == "jpeg" else []
        ok, buf = cv2.imencode(f".{'jpg' if fmt == 'jpeg' else 'png'}", rgb[..., ::-1], params)
        if not ok:
            raise ValueError(f"OpenCV could not encode a {fmt} image")
        return buf.tobytes()
    raise ValueError(f"unknown image format {fmt!r}; choose one of {', '.join(FORMATS)}")


def decode_image(data: bytes, fmt: str, width: int | None, height: int | None) -> np.ndarray:
    """An RGB image from wire bytes in format `fmt`.

    width and height (pixels) are required for the raw formats and, when given, checked
    against what a PNG or JPEG holds. A ProtocolError says what does not fit.
    """
    if fmt not in FORMATS:
        raise ProtocolError(f"unknown image format {fmt!r}; use one of {', '.join(FORMATS)}")
    for name, value in (("width", width), ("height", height)):
        if value is not None and not 0 < value <= MAX_SIDE:
            raise ProtocolError(f"{name} {value} is outside 1…{MAX_SIDE} pixels")
    if fmt in ("rgb24", "simtwo-bgra"):
        if width is None or height is None:
            raise ProtocolError(f"format {fmt} needs width and height")
        if fmt == "simtwo-bgra":
            return simtwo_frame_to_rgb(data, width, height)
        if len(data) != width * height * 3:
            raise ProtocolError(
                f"rgb24 of {width}×{height} has {width * height * 3} bytes, this one {len(data)}"
            )
        return np.frombuffer(data, np.uint8).reshape(height, width, 3).copy()
    w, h = _encoded_size(data, fmt)
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise ProtocolError(f"the {fmt} is {w}×{h}, more than {MAX_SIDE} pixels a side")
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ProtocolError(f"the image bytes are not a readable {fmt}")
    h, w = bgr.shape[:2]
    if (width, height) != (None, None) and (width, height) != (w, h):
        raise ProtocolError(f"the {fmt} is {w}×{h}, the header says {width}×{height}")
    return np.ascontiguousarray(bgr[..., ::-1])


def _encoded_size(data: bytes, fmt: str) -> tuple[int, int]:
    """(width, height) px as a PNG's or JPEG's header states them, the pixels not decoded:
    a few bytes can announce an image of gigabytes."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)  # refused below
            with Image.open(io.BytesIO(data), formats=[_PIL_FORMATS[fmt]]) as im:
                return im.size
    except Image.DecompressionBombError:  # Pillow's own limit, far above MAX_SIDE²
        raise ProtocolError(f"the {fmt} is more than {MAX_SIDE} pixels a side") from None
    except (OSError, ValueError, SyntaxError):
        raise ProtocolError(f"the image bytes are not a readable {fmt}") from None
