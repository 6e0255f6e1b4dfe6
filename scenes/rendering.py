"""Rendering a PyBullet world through a camera model: exact or supersampled, with SimTwo's
floor and sky painted where no body is hit, by TinyRenderer or PyBullet's EGL plugin."""

from __future__ import annotations

import contextlib
import importlib.util
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from scenes._pybullet import pb
from scenes._quiet import quiet_stdout
from scenes.camera import SIMTWO_HEIGHT, SIMTWO_WIDTH, CameraModel, Renderer, view_matrix
from scenes.model import Environment, Pose3D
from scenes.transforms import rotation

Window = tuple[int, int, int, int]  # column, row, width, height of part of a frame, px
_EGL_WINDOW = (2560, 2048)  # PyBullet's EGL plugin draws into this and stretches larger frames
_SKY_RGB = np.array([0.45, 0.6, 0.9]) * 255  # GLEarthSkyDome's sky colour (spec §3.4)
_AMBIENT = 0.21  # GLScene: global 0.3·0.2 + light 0.753·0.2 on the default material


@dataclass(frozen=True, slots=True, kw_only=True)
class RenderSetup:
    """What every render of one PyBullet client shares.

    pixel_shift: (right, down) px the projection moves the image by (`pixel_shift`);
    floor and sky: the background colours as packed RGBA pixels (`background`);
    quiet: whether to silence stdout while rendering (the EGL plugin chatters there).
    """

    client: int
    pixel_shift: tuple[float, float]
    floor: np.uint32
    sky: np.uint32
    quiet: bool


def check_egl_frames(supersample: int, width: int, height: int) -> None:
    """ValueError unless every frame a world renders with the EGL plugin fits its window:
    the image at `width` × `height` px, or SimTwo's 640×480 frame, `supersample` times over."""
    # The largest frame rendered: the image, or SimTwo's frame the ambiguity judge draws.
    largest = (supersample * max(width, SIMTWO_WIDTH), supersample * max(height, SIMTWO_HEIGHT))
    if largest[0] > _EGL_WINDOW[0] or largest[1] > _EGL_WINDOW[1]:
        raise ValueError(f"renderer 'egl' with supersample {supersample}: frames up to "
                         f"{largest[0]}×{largest[1]} px exceed the EGL plugin's "
                         f"{_EGL_WINDOW[0]}×{_EGL_WINDOW[1]}")  # fmt: skip


def load_egl(client: int) -> int:
    """Load PyBullet's EGL renderer plugin into `client`; its plugin id. RuntimeError when
    the plugin is missing or does not load."""
    egl = importlib.util.find_spec("eglRenderer")
    if egl is None or egl.origin is None:
        raise RuntimeError("renderer 'egl': PyBullet's eglRenderer plugin is not installed")
    with quiet_stdout():  # the plugin reports its OpenGL driver on stdout
        plugin = pb.loadPlugin(egl.origin, "_eglRendererPlugin", physicsClientId=client)
    if plugin < 0:
        raise RuntimeError("renderer 'egl': PyBullet could not load the EGL plugin")
    return plugin


def light_direction(env: Environment) -> list[float]:
    """Unit vector from the scene towards its light (world frame)."""
    light = np.asarray(env.light_position, dtype=float)
    return (light / np.linalg.norm(light)).tolist()


def pixel_shift(renderer: Renderer) -> tuple[float, float]:
    """(right, down) px to shift the frustum by so that renders match the pinhole model."""
    # TinyRenderer puts pixel centres half a pixel off OpenGL's (measured: +0.5 px right,
    # -0.5 px down); the EGL plugin's are OpenGL's.
    return (-0.5, 0.5) if renderer == "tiny" else (0.0, 0.0)


def image_options(
    client: int, camera: CameraModel, renderer: Renderer, light: list[float], shadows: bool
) -> dict[str, Any]:
    """`pybullet.getCameraImage`'s keyword arguments for `camera`, the view matrix apart.

    light: unit vector towards the light (world frame)."""
    # Every light argument on every call: PyBullet keeps the last ones otherwise.
    return {
        "projectionMatrix": camera.projection_matrix(pixel_shift(renderer)),
        "renderer": pb.ER_BULLET_HARDWARE_OPENGL if renderer == "egl" else pb.ER_TINY_RENDERER,
        "lightDirection": light,
        "lightColor": [1.0, 1.0, 1.0],
        "lightDistance": 10.0,
        "lightAmbientCoeff": _AMBIENT,
        "lightDiffuseCoeff": 1.0,
        "lightSpecularCoeff": 0.0,
        "shadow": 1 if shadows else 0,
        "physicsClientId": client,
    }


def background(env: Environment, light: list[float]) -> tuple[np.uint32, np.uint32]:
    """(floor, sky) colours as packed RGBA pixels: the floor plane as TinyRenderer would
    light it (normal +z) under `light` (unit vector towards it), the sky dome's or black."""
    lit = min(1.0, _AMBIENT + max(0.0, light[2]))
    floor = _packed(np.asarray(env.floor_color) * lit * 255)
    return floor, _packed(_SKY_RGB if env.sky_dome else np.zeros(3))  # else plain


def render(
    setup: RenderSetup,
    options: dict[str, Any],
    options_camera: CameraModel,
    camera: Pose3D,
    model: CameraModel,
    window: Window | None,
    supersample: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The image seen from camera frame `camera` (world; optical axis local +z, image up
    local +y) through `model`, and which PyBullet body each pixel shows (int32, -1 for none).

    options: `image_options` made for `options_camera`. window: (column, row, width,
    height) of part of the frame to render alone, px. supersample k > 1 renders k × k
    samples per pixel and averages them; the body is that at the sample nearest each
    pixel's centre. Returns RGB uint8 of shape (height, width, 3), row 0 at the top.
    """
    k = supersample
    if k == 1:
        return _render_exact(setup, options, options_camera, camera, model, window)
    u0, v0, w, h = window or (0, 0, model.width, model.height)
    fine = model.resized(model.width * k, model.height * k)
    rgb, bodies = _render_exact(
        setup, options, options_camera, camera, fine, (u0 * k, v0 * k, w * k, h * k)
    )
    # An integer factor makes INTER_AREA the exact mean of each k × k block.
    rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
    return rgb, np.ascontiguousarray(bodies[k // 2 :: k, k // 2 :: k])


def _render_exact(
    setup: RenderSetup,
    options: dict[str, Any],
    options_camera: CameraModel,
    camera: Pose3D,
    model: CameraModel,
    window: Window | None,
) -> tuple[np.ndarray, np.ndarray]:
    """One sample per pixel of `model`'s frame (or of its `window`)."""
    u0, v0, w, h = window or (0, 0, model.width, model.height)
    if model is not options_camera or window is not None:
        projection = model.projection_matrix(setup.pixel_shift, window)
        options = {**options, "projectionMatrix": projection}
    quiet = quiet_stdout() if setup.quiet else contextlib.nullcontext()
    with quiet:
        _, _, rgba, _, seg = pb.getCameraImage(w, h, viewMatrix=view_matrix(camera), **options)
    rgba = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4))
    empty = np.asarray(seg).reshape(h, w) < 0
    if empty.any():
        right, down = _rays(model.focal_length, model.width, model.height)
        _fill_background(
            setup,
            rgba.view(np.uint32).reshape(h, w),
            empty,
            camera,
            right[u0 : u0 + w],
            down[v0 : v0 + h],
        )
    # PyBullet packs the link into the high bits: keep the body.
    bodies = np.where(empty, -1, np.asarray(seg).reshape(h, w) & ((1 << 24) - 1))
    return cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), bodies


@lru_cache(maxsize=16)
def _rays(focal_length: float, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame ray components per column and row (image right = local -x, down = -y)
    of a camera of that focal length (GLScene units) and size (px)."""
    model = CameraModel(focal_length=focal_length, width=width, height=height)
    right = -(np.arange(width) - (width / 2 - 0.5)) / model.fx
    down = -(np.arange(height) - (height / 2 - 0.5)) / model.fy
    right, down = right.astype(np.float32), down.astype(np.float32)
    right.setflags(write=False)  # shared by every later render at this size
    down.setflags(write=False)
    return right, down


def _fill_background(
    setup: RenderSetup,
    pixels: np.ndarray,
    empty: np.ndarray,
    camera: Pose3D,
    right: np.ndarray,
    down: np.ndarray,
) -> None:
    """Paint SimTwo's floor plane and sky where no object was hit (`empty`).

    pixels: the RGBA image viewed as one uint32 per pixel (one store per pixel).
    Drawing the 24 m floor as geometry doubles TinyRenderer's fill cost; a pixel whose
    ray points downwards sees the (flat, uniformly lit) floor instead, else the sky.
    """
    r = rotation(camera).astype(np.float32)
    ray_z = r[2, 0] * right[None, :] + r[2, 1] * down[:, None] + r[2, 2]
    floor = ray_z < 0
    pixels[empty & floor] = setup.floor
    pixels[empty & ~floor] = setup.sky


def _packed(rgb: np.ndarray) -> np.uint32:
    """An RGB colour (0-255) as one opaque RGBA pixel in a uint32."""
    pixel = np.array([*np.clip(np.round(rgb), 0, 255), 255], dtype=np.uint8)
    return pixel.view(np.uint32)[0]
