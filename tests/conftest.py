"""Shared fixtures: the SimTwo compatibility scenes and loaded scenes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import scenes

_DEFAULT_SCENES = Path(__file__).resolve().parents[1].parent / "shared" / "simtwo-scenes"


def simtwo_scenes_folder() -> Path | None:
    """$SIMTWO_SCENES, else ../shared/simtwo-scenes beside the checkout; None if absent."""
    folder = Path(os.environ.get("SIMTWO_SCENES", _DEFAULT_SCENES))
    return folder if (folder / "RobotFactoryPro2022" / "scene.xml").is_file() else None


@pytest.fixture(scope="session")
def simtwo_scenes() -> Path:
    folder = simtwo_scenes_folder()
    if folder is None:
        pytest.skip(
            "SimTwo's scene folders are not here: set SIMTWO_SCENES to a folder holding "
            "RobotFactoryPro2022/, RobotFactoryLite2022/, base/, default/ and CartPole/"
        )
    return folder


@pytest.fixture(scope="session")
def pro2022(simtwo_scenes: Path) -> scenes.Scene:
    return scenes.load(simtwo_scenes / "RobotFactoryPro2022")


@pytest.fixture(scope="session")
def bundled() -> scenes.Scene:
    return scenes.load(scenes.BUNDLED_SCENE)


@pytest.fixture(scope="module")
def pro2022_world(pro2022: scenes.Scene):
    with scenes.World(pro2022) as world:
        yield world


@pytest.fixture(scope="module")
def bundled_world(bundled: scenes.Scene):
    with scenes.World(bundled) as world:
        yield world
