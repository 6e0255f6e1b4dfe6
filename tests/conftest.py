"""Shared fixtures: the SimTwo compatibility scenes and loaded scenes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from helpers import FAST, collect_square

import scenes

_DEFAULT_SCENES = Path(__file__).resolve().parents[1].parent / "shared" / "simtwo-scenes"


_SCENE_FOLDERS = ("RobotFactoryPro2022", "RobotFactoryLite2022", "base", "default", "CartPole")


def simtwo_scenes_folder() -> Path | None:
    """$SIMTWO_SCENES, else ../shared/simtwo-scenes beside the checkout; None if the default
    is absent. A $SIMTWO_SCENES without all the scene folders is an error, not a skip: a
    mistyped path must not skip the compatibility suite."""
    given = os.environ.get("SIMTWO_SCENES")
    folder = Path(given or _DEFAULT_SCENES)
    missing = [n for n in _SCENE_FOLDERS if not (folder / n / "scene.xml").is_file()]
    if not missing:
        return folder
    if given:
        pytest.fail(f"SIMTWO_SCENES={given}: no scene.xml in {', '.join(missing)}", pytrace=False)
    return None


@pytest.fixture(scope="session")
def simtwo_scenes() -> Path:
    folder = simtwo_scenes_folder()
    if folder is None:
        pytest.skip(
            "SimTwo's scene folders are not here: set SIMTWO_SCENES to a folder holding "
            f"{', '.join(n + '/' for n in _SCENE_FOLDERS)}"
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


@pytest.fixture(scope="session")
def tiny(tmp_path_factory, bundled: scenes.Scene) -> Path:
    """A tiny dataset: 5 × 5 spots 1 cm apart × 8 headings, 64×48 px."""
    return collect_square(tmp_path_factory.mktemp("tiny"), bundled, grid=0.01, rotations=8)


@pytest.fixture(scope="session")
def trained(tiny: Path):
    """The default preset trained on `tiny` with the FAST settings."""
    from estimator.training.config import resolve_config
    from estimator.training.train import train

    return train(tiny, resolve_config("default", **FAST), progress=False, log=lambda _: None)


@pytest.fixture(scope="session")
def model_dir(trained, tmp_path_factory) -> Path:
    """`trained` saved as a model directory."""
    from estimator.evaluation.results import save_training

    return save_training(trained, tmp_path_factory.mktemp("model") / "m", progress=False)
