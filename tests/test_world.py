"""The PyBullet world: rotations as PyBullet has them, bodies, degenerate input."""

from __future__ import annotations

import numpy as np
from helpers import BAD_TEXTURES, write

import scenes
from scenes.transforms import quat_from_matrix, rot_xyz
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
    write(tmp_path, scene__xml="<scene><obstacles file='o.xml'/></scene>", o__xml=BAD_TEXTURES)
    (tmp_path / "broken.png").write_bytes(b"\x89PNG not really")
    with scenes.World(scenes.load(tmp_path), width=32, height=24) as world:
        image = world.render_from(scenes.Pose3D(position=(0.0, 0.0, 1.0)))
    assert image.shape == (24, 32, 3)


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
