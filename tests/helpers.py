"""Small helpers the test modules share."""

from __future__ import annotations

from pathlib import Path

import scenes

SIZE = (64, 48)  # px: the tiny datasets' images
FAST = {"repeats": 2, "max_epochs": 12, "batch_size": 32}  # training settings for tiny sets


def collect_square(out: Path, scene: scenes.Scene, supersample: int = 1, **sampling) -> Path:
    """A dataset of the bundled scene's 4 cm square at the field centre, 64×48 px."""
    from estimator.data.collect import collect
    from estimator.data.freespace import free_space
    from estimator.data.sampling import make_spec

    space = free_space(scene, scene.camera.robot)
    spec = make_spec(space, region=(-0.02, -0.02, 0.02, 0.02), **sampling)
    collect(
        scenes.BUNDLED_SCENE,
        out,
        spec,
        size=SIZE,
        workers=1,
        supersample=supersample,
        progress=False,
    )
    return out


def write(folder: Path, **files: str) -> Path:
    """Write files into `folder`; a double underscore in a name stands for a dot."""
    for name, text in files.items():
        (folder / name.replace("__", ".")).write_text(text)
    return folder


BAD_TEXTURES = """<obstacles><cuboid><size x='1' y='1' z='0.01'/>
  <texture name='gone.png' scale='1'/></cuboid>
  <cuboid><size x='1' y='1' z='0.01'/><pos x='2' y='0' z='0'/>
  <texture name='broken.png' scale='1'/></cuboid></obstacles>"""
