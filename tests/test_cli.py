"""The command line: scene info and render, on the bundled scene and on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import pytest

import scenes
from simtwo_bridge.cli import main


def test_scene_info_json(capsys) -> None:
    assert main(["scene", "info", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"robots", "obstacles", "camera", "markers", "warnings"} <= set(d)
    assert d["camera"]["width"] == 640 and d["camera"]["height"] == 480
    assert d["camera"]["K"][0][0] == pytest.approx(226.7717, abs=1e-3)
    assert d["camera"]["K"][0][2] == 319.5
    assert len(d["markers"]) == 49 and d["warnings"] == []
    marker = next(m for m in d["markers"] if m["id"] == 62)
    assert set(marker) >= {"id", "center", "normal", "corners", "mirrored"}
    assert marker["mirrored"] is False and marker["normal"] == [0.0, 1.0, 0.0]
    assert d["robots"][0]["name"] == "AGV"
    assert d["robots"][0]["start_pose"]["theta"] == pytest.approx(1.570796, abs=1e-6)


def test_scene_info_text_names_warnings(tmp_path: Path, capsys) -> None:
    (tmp_path / "scene.xml").write_text("<scene>\n<robot><body file='gone.xml'/></robot>\n</scene>")
    assert main(["scene", "info", str(tmp_path / "scene.xml")]) == 0
    out = capsys.readouterr().out
    assert "camera: none" in out
    assert "scene.xml:2: <robot> file 'gone.xml' not found" in out


def test_render_writes_the_image(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sub" / "view.png"
    args = ["render", "--x", "-0.45", "--y", "0.25", "--theta-deg", "90", "--out", str(out)]
    assert main([*args, "--width", "320", "--height", "240"]) == 0
    image = cv2.imread(str(out))
    assert image.shape == (240, 320, 3)
    rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
    _, ids, _ = scenes.aruco_detector().detectMarkers(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY))
    assert ids is not None and {50, 51, 52, 53} <= set(ids.ravel().tolist())
    assert "wrote" in capsys.readouterr().out


def test_render_defaults_to_the_start_pose(tmp_path: Path) -> None:
    out = tmp_path / "start.png"
    assert main(["render", "--out", str(out), "--width", "160", "--height", "120"]) == 0
    scene = scenes.load(scenes.BUNDLED_SCENE)
    with scenes.World(scene, width=160, height=120, attitude="rest") as world:
        expected = world.render(world.start_pose())
    assert (cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB) == expected).all()
    placed = tmp_path / "placed.png"
    assert main(["render", "--out", str(placed), "--width", "160", "--height", "120",
                 "--attitude", "placed"]) == 0  # fmt: skip
    assert not (cv2.imread(str(placed)) == cv2.imread(str(out))).all()


def test_bad_scene_is_a_clear_error(tmp_path: Path, capsys) -> None:
    (tmp_path / "scene.xml").write_text("<scene>\n<robot>\n</scene>")
    assert main(["scene", "info", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("simtwo-bridge: error: ") and "scene.xml:3: malformed XML" in err
    assert main(["render", str(tmp_path / "missing"), "--out", str(tmp_path / "x.png")]) == 2
    assert "no such scene folder" in capsys.readouterr().err


def test_scene_without_camera_cannot_render(tmp_path: Path, capsys) -> None:
    (tmp_path / "scene.xml").write_text("<scene/>")
    assert main(["render", str(tmp_path), "--out", str(tmp_path / "x.png")]) == 2
    assert "no robot camera" in capsys.readouterr().err


def test_console_script_is_installed() -> None:
    import shutil
    import subprocess
    import sys

    exe = shutil.which("simtwo-bridge", path=str(Path(sys.executable).parent))
    assert exe is not None
    done = subprocess.run(
        [exe, "scene", "info", "--json"], capture_output=True, text=True, check=True
    )
    assert json.loads(done.stdout)["camera"]["height"] == 480
