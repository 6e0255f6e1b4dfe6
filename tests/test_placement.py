"""World poses of markers, parts and the AGV in RobotFactoryPro2022 against spec §6.4–§6.6."""

from __future__ import annotations

import math

import numpy as np
import pytest

import scenes

# ID: visible-face centre, outward normal, PNG right (corner 0→1), PNG up (corner 3→0), mirrored.
WALL_MARKERS = {
    50: ((-0.6950, 0.5690, 0.0995), (0, -1, 0), (0, 0, 1), (-1, 0, 0), False),
    56: ((-0.3365, -0.1500, 0.0995), (1, 0, 0), (0, 0, -1), (0, 1, 0), False),
    60: ((-0.3585, -0.1500, 0.0995), (-1, 0, 0), (0, 0, -1), (0, -1, 0), False),
    62: ((0.6950, -0.5690, 0.0995), (0, 1, 0), (0, 0, -1), (1, 0, 0), True),
}


@pytest.mark.parametrize("marker_id", sorted(WALL_MARKERS))
def test_wall_marker_poses(pro2022: scenes.Scene, marker_id: int) -> None:
    centre, normal, right, up, mirrored = WALL_MARKERS[marker_id]
    m = pro2022.marker(marker_id)
    assert m.center == pytest.approx(centre, abs=1e-4)
    assert m.normal == pytest.approx(normal, abs=1e-9)
    assert m.mirrored is mirrored
    c = np.array(m.corners)
    np.testing.assert_allclose((c[1] - c[0]) / np.linalg.norm(c[1] - c[0]), right, atol=1e-3)
    np.testing.assert_allclose((c[0] - c[3]) / np.linalg.norm(c[0] - c[3]), up, atol=1e-3)
    # SimTwo shows a 55 mm black square: the 50 mm pattern plus its wrapped border.
    assert m.size == pytest.approx(0.055, abs=2e-4)
    assert np.allclose(c @ np.asarray(normal), np.dot(centre, normal), atol=1e-9)  # on the face


def test_all_markers_found(pro2022: scenes.Scene) -> None:
    ids = [m.id for m in pro2022.markers]
    assert ids == sorted([*range(27), *range(30, 36), *range(50, 66)])
    floor = [m for m in pro2022.markers if m.id < 50]
    assert all(m.normal == (0.0, 0.0, 1.0) and not m.mirrored for m in floor)
    assert all(m.size == pytest.approx(0.0598, abs=5e-4) for m in floor)
    # Spec §6.3: marker 0 at (-0.6953, +0.3483), 35 at (+0.6953, -0.1568), corner 0→1 along +x.
    assert pro2022.marker(0).center[:2] == pytest.approx((-0.6953, 0.3483), abs=5e-4)
    assert pro2022.marker(35).center[:2] == pytest.approx((0.6953, -0.1568), abs=5e-4)
    c = np.array(pro2022.marker(17).corners)
    assert (c[1] - c[0])[0] > 0.059 and abs((c[1] - c[0])[1]) < 1e-3


def test_agv_start_pose(pro2022: scenes.Scene) -> None:
    agv = pro2022.robot("AGV")
    assert agv.origin == pytest.approx((-0.001078, 0.0, 0.016343), abs=1e-6)
    pose = scenes.start_pose(agv)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((-0.72608, -0.4, math.pi / 2), abs=1e-5)
    assert agv.main_body.pose.position[2] == pytest.approx(0.01634, abs=1e-5)
    # The plate's geometric centre sits 1.078 mm behind the COM-shifted body origin.
    body = agv.main_body
    centre = scenes.transforms.transform_point(body.pose, body.shape_offset)
    assert centre == pytest.approx((-0.72608, -0.39892, 0.0165), abs=1e-5)
    wheel = agv.solid("WheelLeft").pose.position
    # Beside the plate centre: the wheels turn about the main body with everything else.
    assert wheel == pytest.approx((-0.72608 - 0.0675, -0.39892, 0.0325), abs=1e-5)


def test_part_poses(pro2022: scenes.Scene) -> None:
    centres = {
        "Part1": (-0.690, 0.535, 0.0371),
        "Part2": (-0.540, 0.535, 0.0371),
        "Part3": (-0.400, 0.535, 0.0371),
        "Part4": (-0.30393, -0.00143, 0.0371),
    }
    for name, expected in centres.items():
        body = pro2022.robot(name).main_body
        centre = scenes.transforms.transform_point(body.pose, body.shape_offset)
        assert centre == pytest.approx(expected, abs=2e-5), name
    part = pro2022.robot("Part1")
    assert part.origin == pytest.approx((0.0, -0.00143, 0.035 - 0.00071), abs=1e-5)
    plate = next(s for s in part.shells if s.name == "Plate")
    assert plate.mass == 0.01 and "ferromagnetic" in plate.flags
