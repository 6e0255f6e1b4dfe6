"""The camera model (spec §3) and renders compared with it and with spec §6.6."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

import scenes
from scenes.placement import camera_start_pose
from scenes.transforms import rotation

# Spec §6.6: marker centres at the AGV's start pose (pinhole, continuous pixel coordinates).
START_POSITIONS = {
    50: (328.8, 114.6), 51: (371.1, 114.6), 52: (413.4, 114.6), 53: (455.8, 114.6),
    61: (588.3, 123.4), 0: (330.5, 154.8), 1: (382.0, 154.8), 2: (433.4, 154.8),
    3: (484.9, 154.8), 4: (568.9, 154.8), 34: (334.4, 171.6), 10: (339.7, 194.5),
    11: (485.2, 194.5), 17: (351.1, 244.0), 18: (580.9, 244.0),
}  # fmt: skip
# Near floor markers that OpenCV decodes in any faithful render; of the wall markers 50-53,
# about 11 px wide there, some decode. The rest are a few pixels tall or cut by a wall.
DECODABLE_AT_START = {10, 11, 17, 34}
# Poses (x, y, heading in degrees) that look at markers from several sides and distances.
POSES = [(-0.45, 0.25, 90), (-0.2, -0.35, 90), (0.0, 0.3, -90), (-0.6, 0.0, 0),
         (0.6, -0.2, 90), (-0.1, 0.15, 180), (-0.1, -0.1, 0)]  # fmt: skip


def detect(image: np.ndarray) -> dict[int, np.ndarray]:
    corners, ids, _ = scenes.aruco_detector().detectMarkers(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2) for c, i in zip(corners, ids.ravel(), strict=True)}


def test_simtwo_intrinsics() -> None:
    cam = scenes.CameraModel(focal_length=30)
    assert cam.focal_px == pytest.approx(226.77, abs=0.01)
    assert cam.fov_deg == pytest.approx((109.35, 93.25), abs=0.01)
    np.testing.assert_allclose(
        cam.intrinsics(), [[226.7717, 0, 319.5], [0, 226.7717, 239.5], [0, 0, 1]], atol=1e-4
    )
    small = cam.resized(224, 224)  # same field of view, squeezed like a resized frame
    assert small.fov_deg == cam.fov_deg
    assert (small.fx, small.fy) == pytest.approx((226.7717 * 0.35, 226.7717 * 224 / 480))
    with pytest.raises(ValueError, match="positive"):
        cam.resized(0, 10)


def test_camera_at_start_pose_matches_spec(pro2022: scenes.Scene) -> None:
    pose = camera_start_pose(pro2022)
    assert pose.position == pytest.approx((-0.72608, -0.34892, 0.1165), abs=1e-5)
    r = rotation(pose)
    np.testing.assert_allclose(r[:, 2], (0, 0.866025, -0.5), atol=1e-6)  # forward
    np.testing.assert_allclose(r[:, 1], (0, 0.5, 0.866025), atol=1e-6)  # up
    np.testing.assert_allclose(np.cross(r[:, 2], r[:, 1]), (1, 0, 0), atol=1e-6)  # right


def test_projected_marker_centres_match_spec(pro2022: scenes.Scene) -> None:
    cam = scenes.CameraModel(focal_length=pro2022.camera.focal_length)
    ids = list(START_POSITIONS)
    centres = np.array([pro2022.marker(i).center for i in ids])
    px, in_front = cam.project(camera_start_pose(pro2022), centres)
    assert in_front.all()
    expected = np.array([START_POSITIONS[i] for i in ids]) - 0.5  # to OpenCV's convention
    np.testing.assert_allclose(px, expected, atol=0.6)  # the spec rounds to 0.1 px; our
    # floor markers come from the JPEG's texels, the spec's from their design grid


@pytest.mark.parametrize("world_name", ["pro2022_world", "bundled_world"])
def test_render_at_start_shows_the_listed_markers(world_name: str, request) -> None:
    world = request.getfixturevalue(world_name)
    image = world.render(world.start_pose())
    assert image.shape == (480, 640, 3)
    found = detect(image)
    assert DECODABLE_AT_START <= set(found) <= set(START_POSITIONS)
    assert len(set(found) & {50, 51, 52, 53}) >= 2
    for marker_id, corners in found.items():
        centre = corners.mean(axis=0) + 0.5
        assert np.linalg.norm(centre - START_POSITIONS[marker_id]) < 3.0, marker_id


@pytest.mark.parametrize("world_name", ["pro2022_world", "bundled_world"])
def test_detected_corners_match_the_marker_list(world_name: str, request) -> None:
    world = request.getfixturevalue(world_name)
    scene = world.scene
    errors = []
    for x, y, heading in POSES:
        image = world.render(scenes.Pose2D(x, y, math.radians(heading)))
        camera = world.camera_pose()
        found = detect(image)
        assert found, (x, y, heading)
        for marker_id, corners in found.items():
            projected, in_front = world.camera.project(
                camera, np.array(scene.marker(marker_id).corners)
            )
            assert in_front.all()
            errors.append(np.linalg.norm(corners - projected, axis=1))
    errors = np.concatenate(errors)
    assert len(errors) >= 4 * 25
    assert np.median(errors) < 1.0 and errors.max() < 4.0


def test_smaller_images_keep_the_geometry(pro2022: scenes.Scene) -> None:
    with scenes.World(pro2022, width=320, height=240) as world:
        image = world.render(scenes.Pose2D(-0.45, 0.25, math.pi / 2))
        found = detect(image)
        assert {50, 51, 52, 53} <= set(found)
        camera = world.camera_pose()
        for marker_id in (50, 51, 52, 53):
            projected, _ = world.camera.project(camera, np.array(pro2022.marker(marker_id).corners))
            assert np.abs(found[marker_id] - projected).max() < 2.0


def test_mirrored_markers_do_not_decode_and_ours_do(pro2022_world, bundled_world) -> None:
    # Facing the outgoing warehouse: SimTwo shows 62-65 mirrored; the bundled scene does not.
    pose = scenes.Pose2D(0.3, -0.3, -math.pi / 2)
    assert not {62, 63, 64, 65} & set(detect(pro2022_world.render(pose)))
    assert {64, 65} <= set(detect(bundled_world.render(pose)))
    assert all(pro2022_world.scene.marker(i).mirrored for i in (62, 63, 64, 65))
    assert not any(bundled_world.scene.marker(i).mirrored for i in (62, 63, 64, 65))


def test_rendering_is_deterministic(pro2022_world) -> None:
    a = scenes.Pose2D(0.1, -0.15, 0.0)
    first = pro2022_world.render(a)
    pro2022_world.render(scenes.Pose2D(-0.5, 0.3, 2.0))
    again = pro2022_world.render(a)
    assert np.array_equal(first, again)
    with scenes.World(pro2022_world.scene) as other:
        assert np.array_equal(other.render(a), first)


def test_render_places_the_robot_as_getrobotpos2d_reports(pro2022_world) -> None:
    pose = scenes.Pose2D(0.25, 0.1, -2.5)
    pro2022_world.render(pose)
    body = pro2022_world.solid_pose(0, "BasePlate")
    assert body.position[:2] == pytest.approx((0.25, 0.1))
    x_axis = rotation(body)[:, 0]
    assert math.atan2(x_axis[1], x_axis[0]) == pytest.approx(-2.5)
    camera = pro2022_world.camera_pose()
    # The camera sits 0.05 m ahead of the plate centre, which is 1.08 mm behind the body origin.
    ahead = np.asarray(camera.position[:2]) - np.asarray(body.position[:2])
    assert np.linalg.norm(ahead) == pytest.approx(0.05 + 0.0010784, abs=1e-6)
    # The wheels follow the body: a multibody link, not a separate object.
    wheel = pro2022_world.solid_pose(0, "WheelLeft")
    left = np.asarray(wheel.position[:2]) - np.asarray(body.position[:2])
    assert left @ np.array([-math.sin(-2.5), math.cos(-2.5)]) == pytest.approx(0.0675)


def test_scene_without_camera_cannot_render(simtwo_scenes) -> None:
    scene = scenes.load(simtwo_scenes / "base")
    with (
        scenes.World(scene, width=32, height=24) as world,
        pytest.raises(ValueError, match="no <camera>"),
    ):
        world.render()


def test_unknown_renderer(pro2022: scenes.Scene) -> None:
    with pytest.raises(ValueError, match="choose 'tiny' or 'egl'"):
        scenes.World(pro2022, renderer="vulkan")


def test_egl_renderer_agrees_with_the_camera_model(bundled: scenes.Scene) -> None:
    # Without a GPU the EGL plugin falls back to Mesa's software OpenGL: slow, but the same path.
    pose = scenes.Pose2D(-0.45, 0.25, math.pi / 2)
    with scenes.World(bundled, renderer="egl") as world:
        image = world.render(pose)
        camera = world.camera_pose()
        world.render(scenes.Pose2D(0.3, -0.2, 1.0))
        assert np.array_equal(world.render(pose), image)  # deterministic from the first frame
    found = detect(image)
    assert {50, 51, 52, 53} <= set(found)
    for marker_id, corners in found.items():
        projected, _ = world.camera.project(camera, np.array(bundled.marker(marker_id).corners))
        assert np.abs(corners - projected).max() < 2.5, marker_id


def test_joint_markers_are_drawn(simtwo_scenes) -> None:
    # CartPole's joints set <draw radius='0.005' height='0.1'>: SimTwo shows a small cylinder.
    scene = scenes.load(simtwo_scenes / "CartPole")
    assert all(j.draw is not None and j.draw[0] > 0 for j in scene.robots[0].joints)
    bare = dataclasses.replace(
        scene,
        robots=(
            dataclasses.replace(
                scene.robots[0],
                joints=tuple(dataclasses.replace(j, draw=None) for j in scene.robots[0].joints),
            ),
            *scene.robots[1:],
        ),
    )
    with scenes.World(scene) as a, scenes.World(bare) as b:
        drawn, plain = a.render(), b.render()
    differ = np.argwhere((drawn != plain).any(axis=2))
    assert len(differ) > 0
    # Only around the pivot, which the camera (at y = 2, looking along -y) sees at the centre.
    assert np.abs(differ.mean(axis=0) - [240, 320]).max() < 60


def test_bundled_scene_renders_like_pro2022(pro2022_world, bundled_world) -> None:
    # Same markers at the same image positions, wherever both scenes show a decodable one
    # (not 62-65, which only the bundled scene shows un-mirrored).
    common = 0
    for x, y, heading in [*POSES, (-0.72608, -0.4, 90)]:
        pose = scenes.Pose2D(x, y, math.radians(heading))
        theirs = detect(pro2022_world.render(pose))
        ours = detect(bundled_world.render(pose))
        for marker_id in set(theirs) & set(ours):
            centre_gap = np.linalg.norm(
                theirs[marker_id].mean(axis=0) - ours[marker_id].mean(axis=0)
            )
            assert centre_gap < 1.5, (pose, marker_id)
            common += 1
        # What Pro2022 shows, the bundled scene shows too (give or take a marginal one).
        assert len(set(theirs) - set(ours)) <= 1, (pose, set(theirs) - set(ours))
    assert common >= 25
