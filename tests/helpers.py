"""Small helpers the test modules share."""

from __future__ import annotations

from pathlib import Path


def write(folder: Path, **files: str) -> Path:
    """Write files into `folder`; a double underscore in a name stands for a dot."""
    for name, text in files.items():
        (folder / name.replace("__", ".")).write_text(text)
    return folder


BAD_TEXTURES = """<obstacles><cuboid><size x='1' y='1' z='0.01'/>
  <texture name='gone.png' scale='1'/></cuboid>
  <cuboid><size x='1' y='1' z='0.01'/><pos x='2' y='0' z='0'/>
  <texture name='broken.png' scale='1'/></cuboid></obstacles>"""
