"""The PyBullet world: rotations as PyBullet has them, bodies, degenerate input."""

from __future__ import annotations

import math
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from helpers import BAD_TEXTURES, write

import scenes
from scenes.transforms import heading, quat_from_matrix, rot_xyz, rotation
from scenes.world import pb


def test_rotations_match_pybullets_euler_convention() -> None:
    # SimTwo's rot_deg (x, y, z) → Rz·Ry·Rx is PyBullet's getQuaternionFromEuler (spec §1.3).
    for angles in [(0.3, -0.7, 1.9), (2.0, 0.4, -2.5), (0.0, 1.2, 0.0)]:
        theirs = np.array(pb.getQuaternionFromEuler(angles))
        ours = np.array(quat_from_matrix(rot_xyz(*angles)))
        assert np.allclose(ours, theirs, atol=1e-12) or np.allclose(ours, -theirs, atol=1e-12)
        matrix = np.array(pb.getMatrixFromQuaternion(theirs.tolist())).reshape(3, 3)
        np.testing.assert_allclose(rot_xyz(*angles), matrix, atol=1e-12)


def test_missing_textures_still_render(tmp_path) -> None:
    plain = re.sub(r"<texture[^>]*/>", "", BAD_TEXTURES)
    # Looking straight down (the camera looks along its z) onto both cuboids.
    down = scenes.Pose3D(position=(1.0, 0.0, 2.0), quaternion=(1.0, 0.0, 0.0, 0.0))
    images = []
    for k, obstacles in enumerate((BAD_TEXTURES, plain, "<obstacles/>")):
        folder = tmp_path / str(k)
        folder.mkdir()
        write(folder, scene__xml="<scene><obstacles file='o.xml'/></scene>", o__xml=obstacles)
        (folder / "broken.png").write_bytes(b"\x89PNG not really")
        with scenes.World(scenes.load(folder), width=32, height=24) as world:
            images.append(world.render_from(down))
    textured, untextured, empty = images
    assert textured.shape == (24, 32, 3)
    # Drawn in their plain colour, as if they had no texture at all.
    assert np.array_equal(textured, untextured) and not np.array_equal(textured, empty)


def test_zero_size_shapes_are_left_out(tmp_path) -> None:
    write(
        tmp_path,
        scene__xml="<scene><obstacles file='o.xml'/><robot><body file='r.xml'/></robot></scene>",
        o__xml="<obstacles><sphere><size radius='0.05'/></sphere><cuboid/></obstacles>",
        r__xml="""<robot><solids><cuboid><ID value='b'/><size x='0.1' y='0.1' z='0.1'/></cuboid>
          </solids><shells><sphere><radius value='0'/></sphere></shells></robot>""",
    )
    scene = scenes.load(tmp_path)
    assert len(scene.warnings) == 2
    with scenes.World(scene, width=16, height=12) as world:
        # The floor's plane, the unit cuboid and the robot: the zero sphere is not built.
        assert pb.getNumBodies(physicsClientId=world.client) == 3
        assert len(world.robot_bodies(0)) == 1


def test_world_closes_idempotently(bundled: scenes.Scene) -> None:
    world = scenes.World(bundled, width=16, height=12)
    client = world.client
    world.close()
    world.close()
    assert not pb.isConnected(client)


def _elevation(camera) -> float:
    """Degrees above the horizon of the camera's optical axis (its local +z)."""
    return math.degrees(math.asin(rotation(camera)[2, 2]))


def test_at_rest_the_agv_stands_as_the_physics_settles_it(bundled: scenes.Scene) -> None:
    from sim.simulator import Sim

    pose = scenes.Pose2D(0.1, -0.2, 0.7)
    with scenes.World(bundled, width=64, height=48, attitude="rest") as rest, scenes.World(
        bundled, width=64, height=48
    ) as placed:  # fmt: skip
        offset = rest.rest_offset(rest.camera_robot)
        rest.render(pose)
        placed.render(pose)
        # The wheels start 1 mm inside the field and the slide pad 0.5 mm inside (spec §6.6):
        # the AGV rises and tips back onto its pad.
        assert 0.0005 < offset.position[2] < 0.0015
        assert 0.3 < _elevation(rest.camera_pose()) - _elevation(placed.camera_pose()) < 0.8
        main = bundled.robots[rest.camera_robot].main_body.name
        at_rest = rest.solid_pose(rest.camera_robot, main)
        assert at_rest.position[:2] == pytest.approx((pose.x, pose.y), abs=1e-9)
        assert heading(at_rest) == pytest.approx(pose.theta, abs=1e-9)  # GetRobotPos2D = pose
        with Sim(bundled, image_size=(64, 48)) as sim:
            for _ in range(25):  # 1 s standing still
                sim.step()
            physical = sim.world.camera_pose()
        assert _elevation(physical) == pytest.approx(_elevation(rest.camera_pose()), abs=0.05)
        assert physical.position[2] == pytest.approx(rest.camera_pose().position[2], abs=2e-4)


def test_an_unknown_attitude_is_refused(bundled: scenes.Scene) -> None:
    with pytest.raises(ValueError, match="unknown attitude 'level'"):
        scenes.World(bundled, attitude="level")


def test_supersampling_averages_a_finer_render(bundled: scenes.Scene) -> None:
    pose = scenes.Pose2D(0.1, -0.2, 0.7)  # markers and obstacle edges in view
    with (
        scenes.World(bundled, width=64, height=48, attitude="rest", supersample=2) as world,
        scenes.World(bundled, width=128, height=96, attitude="rest") as fine,
        scenes.World(bundled, width=64, height=48, attitude="rest") as plain,
    ):
        for w in (world, fine, plain):  # the robot's own parts are in view
            w.set_robot_pose(w.camera_robot, pose)
        camera = world.camera_pose()
        image, bodies = world.render_with_bodies(camera)
        detail, detail_bodies = fine.render_with_bodies(camera)
        one_sample = plain.render_from(camera)
        window = world.render_from(camera, window=(10, 6, 20, 16))
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    mean = detail.reshape(48, 2, 64, 2, 3).astype(float).mean(axis=(1, 3))
    assert np.abs(image - mean).max() <= 0.5  # each pixel: its 2 × 2 samples' mean, rounded
    assert np.array_equal(bodies, detail_bodies[1::2, 1::2])
    assert np.array_equal(window, image[6:22, 10:30])  # a part is the whole frame's pixels
    # Edges blend: pixels the single-sample render gives one side's colour come out between.
    changed = np.any(image != one_sample, axis=2)
    assert 0.01 < changed.mean() < 0.5


@pytest.mark.parametrize("k", [0, -2, 1.5, True])
def test_a_bad_supersample_is_refused(bundled: scenes.Scene, k) -> None:
    with pytest.raises(ValueError, match="supersample must be a whole number"):
        scenes.World(bundled, supersample=k)


def test_egl_refuses_frames_larger_than_its_window(bundled: scenes.Scene) -> None:
    # The ambiguity judge draws SimTwo's 640×480 frame: ×5 is 3200 px wide.
    with pytest.raises(ValueError, match="3200×2400 px exceed the EGL plugin's 2560×2048"):
        scenes.World(bundled, width=224, height=168, renderer="egl", supersample=5)


def test_rebuilt_things_write_only_to_the_worlds_scratch_folder(tmp_path, monkeypatch) -> None:
    # A textured thing rebuilt twice (SetThingSize, MeshThing): its texture and box mesh go to
    # the world's own scratch folder, never the current directory, and the texture file is
    # written and loaded once for the world's life.
    folder, cwd = tmp_path / "scene", tmp_path / "cwd"
    folder.mkdir()
    cwd.mkdir()
    write(
        folder,
        scene__xml="<scene><things file='t.xml'/></scene>",
        t__xml="""<things><cuboid><ID value='box'/><size x='0.1' y='0.1' z='0.1'/>
  <pos x='0' y='0' z='0.05'/><texture name='tex.png' scale='1'/></cuboid></things>""",
    )
    cv2.imwrite(str(folder / "tex.png"), np.full((4, 4, 3), 200, np.uint8))
    scene = scenes.load(folder)
    monkeypatch.chdir(cwd)
    with scenes.World(scene, width=16, height=12) as world:
        scratch = Path(world._tmp.name)
        world.rebuild_thing(0, scene.things[0])
        world.rebuild_thing(0, scene.things[0])
        files = sorted(p.name for p in scratch.iterdir())
        assert world.revision == 2  # what caches the things' bodies looks again
        world.delete_thing(0)
        assert world.revision == 3
    assert list(cwd.iterdir()) == []
    assert files == ["box1.obj", "box2.obj", "box3.obj", "texture0.png"]
