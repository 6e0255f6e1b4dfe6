"""SimTwo's sensors in the PyBullet world (spec §2.6), on small scenes whose geometry gives
every reading by hand, and on RobotFactoryLite2022's AGV."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from helpers import write

import scenes
from scenes import Pose2D
from scenes.model import Pose3D, Sensor
from sim.api.base import ScriptError
from sim.sensors import SensorState, apply_noise, inside_polygons, solenoid_force, str_to_int
from sim.simulator import Sim

# A 5 kg box robot at the origin (body frame at z = 0.025) whose ray sensors start at
# x = 0.06 and point along +x, floor-line sensors at x = 0.08 pointing down.
PROBE = """<robot><solids><cuboid><ID value='Body'/><mass value='5'/>
  <size x='0.1' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/></cuboid></solids>
<sensors>
  <IRSharp><ID value='sharp'/><pos x='0.06' y='0' z='0'/></IRSharp>
  <IRSharp><ID value='short'/><beam length='0.1'/><pos x='0.06' y='0' z='0'/></IRSharp>
  <capacitive><ID value='cap'/><pos x='0.06' y='0' z='0'/></capacitive>
  <capacitive><ID value='cap_short'/><beam length='0.1'/><pos x='0.06' y='0' z='0'/></capacitive>
  <inductive><ID value='ind'/><pos x='0.06' y='0' z='0'/></inductive>
  <RFID><ID value='rfid'/><pos x='0.06' y='0' z='0'/></RFID>
  <ranger2d><ID value='ranger'/><beam length='0.8' angle='90' rays='3'/>
    <pos x='0.06' y='0' z='0'/></ranger2d>
  <floorline><ID value='line'/><beam length='0.1' final_width='0.02'/><tag value='black'/>
    <pos x='0.08' y='0' z='0'/><rot_deg x='0' y='90' z='0'/></floorline>
  <floorline><ID value='half'/><beam length='0.1' final_width='0.04' rays='4'/>
    <tag value='black'/><pos x='0.08' y='0' z='0'/><rot_deg x='0' y='90' z='0'/></floorline>
  <floorline><ID value='red'/><beam length='0.1' final_width='0.02'/><tag value='red'/>
    <pos x='0.08' y='0' z='0'/><rot_deg x='0' y='90' z='0'/></floorline>
  <IRSharp><ID value='slow'/><period value='0.05'/><pos x='0.06' y='0' z='0'/></IRSharp>
  <capacitive><ID value='noisy'/><noise offset='0.5' gain='2'/><pos x='0.06' y='0' z='0'/>
  </capacitive>
  <imu><ID value='imu'/></imu>
  <IR><ID value='ir'/></IR>
</sensors></robot>"""
SHARP, SHORT, CAP, CAP_SHORT, IND, RFID, RANGER, LINE, HALF, RED, SLOW, NOISY, IMU, IR = range(14)

# A metallic 5 cm box; in front of it (−x) a 1 cm plate, shell '42', tagged for RFID.
TARGET = """<robot><solids><cuboid><ID value='Target'/><mass value='1'/>
  <size x='0.05' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/><metallic/></cuboid></solids>
<shells><cuboid><ID value='42'/><size x='0.01' y='0.1' z='0.05'/><pos x='-0.03' y='0' z='0'/>
  <rfidtag/></cuboid></shells></robot>"""

OBSTACLES = """<obstacles>
  <cuboid><ID value='wall'/><size x='0.1' y='2' z='0.2'/><pos x='0.6' y='0' z='0.1'/></cuboid>
  <cuboid><ID value='post'/><size x='0.1' y='0.2' z='0.2'/><pos x='0.25' y='-0.25' z='0.1'/>
  </cuboid>
  <cuboid><ID value='mat'/><size x='0.5' y='0.5' z='0.002'/><pos x='2' y='0' z='0.001'/>
  </cuboid>
</obstacles>"""


def _square(x0: float, x1: float, y0: float, y1: float, tag: str) -> str:
    corners = ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
    nodes = "".join(f"<vertice x='{x}' y='{y}' z='0'/>" for x, y in corners)
    return f"<polygon>{nodes}<tag value='{tag}'/></polygon>"


TRACK = (
    f"<track>{_square(0.085, 0.5, -0.3, 0.3, 'black')}{_square(1.7, 2.2, -0.2, 0.2, 'black')}"
    "</track>"
)

WORLD_SENSORS = """<sensors>
  <IRSharp><ID value='world_sharp'/><pos x='0.06' y='0.5' z='0.025'/></IRSharp>
  <IRSharp><ID value='world_none'/><beam length='0.3'/><pos x='0.06' y='0.5' z='0.025'/>
    <rot_deg x='0' y='0' z='180'/></IRSharp>
</sensors>"""


@pytest.fixture
def bench(tmp_path: Path) -> scenes.Scene:
    write(
        tmp_path,
        scene__xml="""<scene><track file='track.xml'/><obstacles file='obstacles.xml'/>
  <robot><ID name='probe'/><body file='probe.xml'/></robot>
  <robot><ID name='target'/><pos x='0.3' y='0' z='0'/><body file='target.xml'/></robot>
  <sensors file='world.xml'/></scene>""",
        probe__xml=PROBE,
        target__xml=TARGET,
        obstacles__xml=OBSTACLES,
        track__xml=TRACK,
        world__xml=WORLD_SENSORS,
    )
    return scenes.load(tmp_path)


def _refresh(sim: Sim) -> None:
    """Measure every sensor now, where the bodies stand (the next period would)."""
    sim.api._sensors.measure(sim.api._sensors.all)


def test_an_ir_sharp_reads_the_distance_to_what_it_faces(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        # The shell in front of the target: its face at x = 0.3 − 0.035, the ray from 0.06.
        assert api.GetSensorVal(0, SHARP) == pytest.approx(0.205, abs=1e-3)
        sim.step()  # still there after the physics has run a period
        assert api.GetSensorVal(0, SHARP) == pytest.approx(0.205, abs=1e-3)
        # Nothing within 0.1 m: SimTwo's GetSensorVal says −1, the measure itself is 0.
        assert api.GetSensorVal(0, SHORT) == -1.0
        np.testing.assert_array_equal(api.GetSensorValues(0, SHORT), [[0.0]])
        # The target turned round: now its own 5 cm body faces the ray.
        api.SetRobotPos(1, 0.3, 0.0, 0.0, math.pi)
        _refresh(sim)
        assert api.GetSensorVal(0, SHARP) == pytest.approx(0.215, abs=1e-3)
        # The target gone: the wall's face at x = 0.55.
        api.SetRobotPos(1, 0.3, 3.0, 0.0, 0.0)
        _refresh(sim)
        assert api.GetSensorVal(0, SHARP) == pytest.approx(0.49, abs=1e-3)


def test_hit_rules_of_capacitive_inductive_and_rfid(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        # The RFID plate is hit first: tagged '42', not metallic.
        read = [api.GetSensorVal(0, i) for i in (CAP, CAP_SHORT, IND, RFID)]
        assert read == [1.0, 0.0, 0.0, 42.0]  # the short capacitive sees nothing: 0, not −1
        api.SetRobotPos(1, 0.3, 0.0, 0.0, math.pi)  # the metallic body first, no tag
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in (CAP, IND, RFID)] == [1.0, 1.0, 0.0]
        api.SetRobotPos(1, 0.3, 3.0, 0.0, 0.0)  # only the wall: an obstacle, no flags
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in (CAP, IND, RFID)] == [1.0, 0.0, 0.0]
        # Kinds that measure nothing here read −1.
        assert api.GetSensorVal(0, IMU) == -1.0 and api.GetSensorVal(0, IR) == -1.0
        # A noise model with offset 0.5 and gain 2 and no deviation: 2·1 + 0.5.
        assert api.GetSensorVal(0, NOISY) == 2.5


def test_a_ranger2d_fans_its_rays_over_its_angle(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        values = api.GetSensorValues(0, RANGER)
        assert values.shape == (3, 1)
        # Ray 0 at −45° meets the post's y = −0.15 face after 0.15·√2; ray 1 the target's
        # plate; ray 2 at +45° the wall's x = 0.55 face after 0.49·√2.
        np.testing.assert_allclose(
            values[:, 0], [0.15 * math.sqrt(2), 0.205, 0.49 * math.sqrt(2)], atol=1e-3
        )
        assert api.GetSensorVal(0, RANGER) == -1.0  # SimTwo never flags a ranger's measure
        api.SetRobotPos(0, 5.0, 5.0, 0.0, 0.0)  # out in the open
        _refresh(sim)
        np.testing.assert_array_equal(api.GetSensorValues(0, RANGER), [[-1.0]] * 3)


def test_floor_lines_see_the_tagged_polygons_under_them(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        # Rays at x = 0.07, 0.08, 0.09 (3 × 3) and 0.07, 0.09 (2 × 2); the black polygon
        # starts at x = 0.085.
        assert api.GetSensorVal(0, LINE) == pytest.approx(1 / 3)
        assert api.GetSensorVal(0, HALF) == pytest.approx(0.5)
        assert api.GetSensorVal(0, RED) == 0.0  # no polygon tagged red
        api.SetRobotPos(0, 0.1, 0.0, 0.0, 0.0)  # every ray over the polygon
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in (LINE, HALF, RED)] == [1.0, 1.0, 0.0]
        sim.step()  # and after a period of physics
        assert [api.GetSensorVal(0, i) for i in (LINE, HALF, RED)] == [1.0, 1.0, 0.0]
        api.SetRobotPos(0, -1.0, 0.0, 0.0, 0.0)  # off the track
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in (LINE, HALF)] == [0.0, 0.0]
        # Over the second black polygon, but a 2 mm mat covers the floor: the rays never
        # reach SimTwo's floor plane, so the sensor reads 0.
        api.SetRobotPos(0, 1.69, 0.0, 0.0, 0.0)
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in (LINE, HALF)] == [0.0, 0.0]


def test_measurements_refresh_every_period(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        assert api.GetSensorVal(0, SLOW) == pytest.approx(0.205, abs=1e-3)
        api.SetRobotPos(1, 0.3, 0.0, 0.0, math.pi)  # 1 cm further now
        for _ in range(30):  # 30 ms: the 10 ms sensor has refreshed, the 50 ms one not
            sim.physics.step()
        assert api.GetSensorVal(0, SHARP) == pytest.approx(0.215, abs=1e-3)
        assert api.GetSensorVal(0, SLOW) == pytest.approx(0.205, abs=1e-3)
        for _ in range(25):  # 55 ms: past its period
            sim.physics.step()
        assert api.GetSensorVal(0, SLOW) == pytest.approx(0.215, abs=1e-3)


def test_sensor_indices_and_the_global_list(bench) -> None:
    with Sim(bench, image_size=(64, 48)) as sim:
        api = sim.api
        assert api.GetSensorIndex(0, "rfid") == RFID
        assert api.GetSensorIndex(0, "RFID") == -1  # SimTwo compares IDs case-sensitively
        assert api.GetSensorIndex(1, "rfid") == -1
        # SimTwo's global list holds every sensor: the robots', then the scene's files.
        assert api.GetGlobalSensorIndex("sharp") == SHARP
        world_sharp = api.GetGlobalSensorIndex("world_sharp")
        assert world_sharp == len(bench.robots[0].sensors)
        assert api.GetGlobalSensorVal(world_sharp) == pytest.approx(0.49, abs=1e-3)
        # GetGlobalSensorVal does not look at the flag: an IRSharp seeing nothing reads 0.
        assert api.GetGlobalSensorVal(world_sharp + 1) == 0.0
        np.testing.assert_array_equal(api.GetGlobalSensorValues(world_sharp + 1), [[0.0]])
        api.SetSensorColor(0, SHARP, 255, 0, 51)
        assert api._sensors.robots[0][SHARP].color[:3] == (1.0, 0.0, 0.2)
        with pytest.raises(ScriptError, match="GetSensorVal"):
            api.GetSensorVal(0, 99)


def test_rays_skip_their_own_body_and_absolute_coords_are_the_files(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene><obstacles file='o.xml'/>
  <robot><rot_deg x='0' y='0' z='90'/><body file='r.xml'/></robot></scene>""",
        o__xml="""<obstacles><cuboid><ID value='wall'/><size x='2' y='0.1' z='0.2'/>
  <pos x='0' y='0.6' z='0.1'/></cuboid></obstacles>""",
        r__xml="""<robot><solids><cuboid><ID value='Body'/><mass value='5'/>
  <size x='0.1' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/></cuboid></solids><sensors>
  <IRSharp><ID value='rel'/><pos x='0.06' y='0' z='0'/></IRSharp>
  <IRSharp><ID value='abs'/><absolute_coords/><pos x='0.06' y='0' z='0.025'/></IRSharp>
  <IRSharp><ID value='inside'/><pos x='0' y='0' z='0'/></IRSharp>
</sensors></robot>""",
    )
    with Sim(scenes.load(tmp_path), image_size=(64, 48)) as sim:
        # Turned to face +y: the wall's face at y = 0.55. absolute_coords are in the robot
        # file's frame, fixed to the body before SimTwo places it.
        read = [sim.api.GetSensorVal(0, i) for i in range(3)]
        assert read == pytest.approx([0.49, 0.49, 0.55], abs=1e-3)  # the last from inside


def test_things_are_sensed_and_deleted_ones_forgotten(tmp_path: Path) -> None:
    write(
        tmp_path,
        scene__xml="""<scene><things file='t.xml'/><robot><body file='r.xml'/></robot></scene>""",
        t__xml="""<things><cuboid><ID value='can'/><mass value='0.1'/>
  <size x='0.05' y='0.05' z='0.05'/><pos x='0.2' y='0' z='0.025'/><metallic/></cuboid></things>""",
        r__xml="""<robot><solids><cuboid><ID value='Body'/><mass value='5'/>
  <size x='0.1' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/></cuboid></solids><sensors>
  <inductive><ID value='ind'/><pos x='0.06' y='0' z='0'/></inductive>
  <capacitive><ID value='cap'/><pos x='0.06' y='0' z='0'/></capacitive>
</sensors></robot>""",
    )
    with Sim(scenes.load(tmp_path), image_size=(64, 48)) as sim:
        api = sim.api
        assert [api.GetSensorVal(0, i) for i in range(2)] == [1.0, 1.0]  # the metallic can
        api.SetThingSize(0, 0.06, 0.05, 0.05)  # rebuilt as a new PyBullet body
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in range(2)] == [1.0, 1.0]  # still metallic
        api.DeleteThing("can")
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in range(2)] == [0.0, 0.0]
        # A box added where the can was (PyBullet may give it the can's id): not metallic.
        api.AddThingBox("box", 0.1, 0.2, 0.0, 0.025, 0.05, 0.05, 0.05, 0)
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in range(2)] == [0.0, 1.0]


PULLER = """<robot><solids><cuboid><ID value='Body'/><mass value='5'/>
  <size x='0.1' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/></cuboid></solids>
<sensors>
  <solenoid><ID value='magnet'/><beam length='0.05'/><pos x='0.06' y='0' z='0'/>
    <force fmax='10' k2='1'/></solenoid>
  <inductive><ID value='ind'/><pos x='0.06' y='0' z='0'/></inductive>
</sensors></robot>"""


def _puck_scene(folder: Path, flag: str) -> scenes.Scene:
    write(
        folder,
        scene__xml="""<scene><robot><body file='puller.xml'/></robot>
  <robot><pos x='0.095' y='0' z='0'/><body file='puck.xml'/></robot></scene>""",
        puller__xml=PULLER,
        puck__xml=f"""<robot><solids><cuboid><ID value='Puck'/><mass value='0.2'/>
  <size x='0.04' y='0.04' z='0.04'/><pos x='0' y='0' z='0.02'/>{flag}</cuboid></solids></robot>""",
    )
    return scenes.load(folder)


@pytest.mark.parametrize("flag", ["<ferromagnetic/>", ""])
def test_a_driven_solenoid_pulls_a_ferromagnetic_body(tmp_path: Path, flag: str) -> None:
    with Sim(_puck_scene(tmp_path, flag), image_size=(64, 48)) as sim:
        api = sim.api
        assert api.GetSensorVal(0, 0) == (1.0 if flag else 0.0)
        assert api.GetSensorVal(0, 1) == 0.0  # ferromagnetic is not metallic
        start, puller = sim.physics.robot_pose(1).x, sim.physics.robot_pose(0).x
        for _ in range(5):  # not driven: nothing moves
            sim.step()
        assert sim.physics.robot_pose(1).x == pytest.approx(start, abs=1e-4)
        api.SetSensorVin(0, 0, 1)
        for _ in range(5):  # 0.2 s driven
            sim.step()
        moved = start - sim.physics.robot_pose(1).x
        if flag:  # 4.9 N at 1.5 cm against 1.9 N of friction: pulled onto the puller
            assert moved > 0.01
        else:
            assert moved == pytest.approx(0.0, abs=1e-4)
        assert sim.physics.robot_pose(0).x == pytest.approx(puller, abs=1e-3)


def test_the_solenoid_force_law() -> None:
    assert solenoid_force(1, 10, 1, 0.015) == pytest.approx(0.5 * 10 / 1.015**2)
    assert solenoid_force(2, 10, 0.5, -1) == pytest.approx(10.0)  # a negative distance is 0


def test_helpers_follow_pascal_and_simtwo() -> None:
    assert [str_to_int(s) for s in ("03", "-7", "$1F", "0x10", "part_body", "", "3 ")] == [
        3, -7, 31, 16, 0, 0, 0,
    ]  # fmt: skip
    square = [np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)])]
    points = np.array([(0.5, 0.5), (0.0, 0.5), (1.0, 0.5), (0.5, 0.0), (0.5, 1.0), (2, 0.5)])
    # SimTwo's even-odd test keeps the left and bottom edges, not the right and top ones.
    assert inside_polygons(points, square).tolist() == [True, True, False, True, False, False]


def test_the_ir_sharp_noise_model() -> None:
    noise = {"var_k": 1e-4, "var_d": 2e-4, "offset": 0.1, "gain": 1.0, "stdev": 0, "stdev_p": 0}
    model = Sensor(kind="IRSharp", name="n", body=None, pose=Pose3D(), noise=noise)
    state = SensorState(model, None, None, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1),
                        has_measure=True)  # fmt: skip
    rng = np.random.default_rng(1)
    draws = []
    for _ in range(4000):
        state.values[0] = 0.5
        apply_noise(state, rng)
        draws.append(state.values[0])
    # iv = gain·d + offset = 0.6; σ = √(var_d·d + var_k)·iv²/gain = √(2e-4)·0.36
    assert np.mean(draws) == pytest.approx(0.5, abs=4e-4)
    assert np.std(draws) == pytest.approx(math.sqrt(2e-4) * 0.36, rel=0.05)
    state.has_measure, state.values[0] = False, 0.0  # no measure: no noise
    apply_noise(state, rng)
    assert state.values[0] == 0.0


# --- RobotFactoryLite2022's AGV --------------------------------------------------------------


@pytest.fixture(scope="module")
def lite(simtwo_scenes: Path) -> scenes.Scene:
    return scenes.load(simtwo_scenes / "RobotFactoryLite2022")


def test_the_agv_sensors_resolve_by_id(lite) -> None:
    with Sim(lite, image_size=(64, 48)) as sim:
        api = sim.api
        ids = ["Line0", "Line1", "Line2", "Line3", "Line4", "solenoid1", "MicroSwitch", "RFID"]
        assert [api.GetSensorIndex(0, n) for n in ids] == list(range(8))
        assert api.GetSensorIndex(0, "microswitch") == -1
        assert api.GetGlobalSensorIndex("MicroSwitch") == 6  # the AGV's, in the global list


def test_the_agv_line_sensors_follow_the_track(lite) -> None:
    with Sim(lite, image_size=(64, 48)) as sim:
        api = sim.api
        # Along the black centre line (y = ±0.015): the five sensors are 16 mm apart with a
        # 3 × 3 grid 3 mm apart each, so Line2 is on it, Line1 and Line3 have one row of
        # three on it, Line0 and Line4 none.
        sim.world.set_robot_pose(0, Pose2D(0.3, 0.0, 0.0))
        _refresh(sim)
        lines = [api.GetSensorVal(0, i) for i in range(5)]
        assert lines == pytest.approx([0.0, 1 / 3, 1.0, 1 / 3, 0.0])
        sim.world.set_robot_pose(0, Pose2D(0.3, 0.07, 0.0))  # between the lines
        _refresh(sim)
        assert [api.GetSensorVal(0, i) for i in range(5)] == [0.0] * 5


def test_the_agv_senses_a_part_in_front_of_it(lite) -> None:
    with Sim(lite, image_size=(64, 48)) as sim:
        api = sim.api
        part = sim.physics.robot_pose(4)  # Part4, on the track, turned so its plates face +x
        assert part.theta == pytest.approx(math.pi / 2)
        # The ferromagnetic plate's face is 31.1 mm ahead of the part's centre of mass (placed
        # before a shell's mass moved that centre), the '03' tag's 32.5 mm. The AGV heads −x
        # with its solenoid's housing (the front, 0.096 m ahead of its body) 2 mm off the plate.
        sim.world.set_robot_pose(0, Pose2D(part.x + 0.0311 + 0.098, part.y, math.pi))
        _refresh(sim)
        assert api.GetSensorVal(0, 5) == 1.0  # solenoid1 (0.08 to 0.10 m): the plate
        assert api.GetSensorVal(0, 7) == 3.0  # RFID (0.08 to 0.13 m): the shell called '03'
        assert api.GetSensorVal(0, 6) == -1.0  # MicroSwitch: its beam ends at 0.09 m
        sim.world.set_robot_pose(0, Pose2D(part.x + 0.0311 + 0.12, part.y, math.pi))
        _refresh(sim)  # 2.4 cm off: out of the solenoid's reach, not of the RFID reader's
        assert [api.GetSensorVal(0, i) for i in (5, 7)] == [0.0, 3.0]
