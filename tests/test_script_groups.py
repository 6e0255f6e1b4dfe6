"""Each group of SimTwo's script API from a small Pascal script of our own, through the real
host and link, against values worked out by hand from SimTwo's definitions: a ray sensor at
a known distance, the sheet, a Matrix product and inverse, a UDP buffer, a PID step response,
the wrap of GetAxisPos, and bodies set and read."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest
from helpers import write

import scenes
from pascal.build import INSTALL_HINT, compile_script
from pascal.dispatch import Dispatcher
from pascal.lockstep import Host
from sim.simulator import Sim


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    if shutil.which("fpc") is None:
        pytest.skip(f"Free Pascal (fpc) is not on the PATH: {INSTALL_HINT}")
    return tmp_path_factory.mktemp("pascal-cache")


def run(cache: Path, folder: Path, script: str, scene: scenes.Scene, calls: int) -> list[str]:
    """The script's WriteLn lines over `calls` script periods of `scene`'s sim; fails on a
    run-time error."""
    binary = compile_script(write(folder, control__pas=script) / "control.pas", cache)
    outcomes = []
    with Sim(scene, image_size=(64, 48)) as sim, Host(
        binary, period=sim.period, dt=sim.physics.dt, udp=None
    ) as host:  # fmt: skip
        dispatcher = Dispatcher(sim.api)
        for _ in range(calls):
            sim.step(lambda api: outcomes.append(host.control(dispatcher, sim.time)))
            assert outcomes[-1].error is None, outcomes[-1].error
    return [line for out in outcomes for line in out.log]


# A box robot whose IRSharp, 6 cm ahead of its centre, faces a wall whose face is at x = 0.5.
PROBE = """<robot><solids><cuboid><ID value='Body'/><mass value='5'/>
  <size x='0.1' y='0.1' z='0.05'/><pos x='0' y='0' z='0.025'/></cuboid></solids>
<sensors><IRSharp><ID value='front'/><pos x='0.06' y='0' z='0'/></IRSharp></sensors></robot>"""
WALL = """<obstacles><cuboid><ID value='wall'/><size x='0.1' y='2' z='0.2'/>
  <pos x='0.55' y='0' z='0.1'/></cuboid></obstacles>"""


@pytest.fixture
def probe(tmp_path: Path) -> scenes.Scene:
    (tmp_path / "scene").mkdir()
    folder = write(tmp_path / "scene", scene__xml="<scene><obstacles file='wall.xml'/><robot>"
                   "<ID name='probe'/><body file='probe.xml'/></robot></scene>",
                   probe__xml=PROBE, wall__xml=WALL)  # fmt: skip
    return scenes.load(folder)


def test_sensors_solids_and_the_sheet_from_a_script(cache, tmp_path, probe) -> None:
    script = """
procedure Control;
var i: Integer; p: TPoint3D; R: Matrix;
begin
  i := GetSensorIndex(0, 'front');
  WriteLn(Format('%d %d %.4f', [i, GetSensorIndex(0, 'Front'), GetSensorVal(0, i)]));
  SetSolidPos(0, 0, 0.1, 0.0, 0.025);
  p := GetSolidPos(0, 0);
  WriteLn(Format('%.4f %.4f', [p.x, GetSensorVal(0, i)]));
  R := GetSolidRotMat(0, 0);
  WriteLn(Format('%d %d %.3f', [MNumRows(R), MNumCols(R), Mgetv(R, 0, 0) + Mgetv(R, 1, 1)]));
  SetRCValue(2, 3, '=2*21');
  SetRCValue(2, 4, '[Go]');
  WriteLn(Format('%.1f %s %d', [GetRCValue(2, 3), GetRCText(2, 4), Ord(RCButtonPressed(2, 4))]));
end;
"""
    lines = run(cache, tmp_path, script, probe, 1)
    # 0.5 − 0.06 = 0.44 m; IDs are case-sensitive, as SimTwo's IndexFromID
    assert lines[0] == "0 -1 0.4400"
    # the robot moved 10 cm: the solid is there at once, the sensor reads at its next refresh
    assert lines[1] == "0.1000 0.4400"
    assert lines[2] == "3 3 2.000"  # an unrotated body: the identity
    assert lines[3] == "42.0 [Go] 0"  # a formula's value; a button nobody pressed


def test_matrices_and_udp_buffers_from_a_script(cache, tmp_path, probe) -> None:
    script = """
var NetBuf: TUDPBuffer;
procedure Control;
var A, B, C, D: Matrix; s: string;
begin
  A := Mzeros(2, 2);
  Msetv(A, 0, 0, 4); Msetv(A, 0, 1, 7); Msetv(A, 1, 0, 2); Msetv(A, 1, 1, 6);
  B := Minv(A);
  C := Mmult(A, B);
  D := Mtran(A);
  WriteLn(Format('%.4f %.4f %.4f %.4f', [Mgetv(B, 0, 0), Mgetv(B, 0, 1), Mgetv(B, 1, 0),
    Mgetv(B, 1, 1)]));
  WriteLn(Format('%.6f %.6f %.0f', [Mgetv(C, 0, 0), Mgetv(C, 0, 1), Mgetv(D, 0, 1)]));
  MatrixToRange(5, 1, A);
  WriteLn(Format('%.0f', [MallNorm(RangeToMatrix(5, 1, 2, 2))]));
  ClearUDPBuffer(NetBuf);
  NetPutByte(NetBuf, Ord('H'));
  NetPutWord(NetBuf, 1000);
  NetPutInt(NetBuf, -2);
  s := NetStringBuffer(NetBuf);
  WriteLn(Format('%d %d %d %d %d', [Length(s), Ord(s[1]), Ord(s[2]), Ord(s[3]), Ord(s[4])]));
end;
"""
    lines = run(cache, tmp_path, script, probe, 1)
    # det = 4·6 − 7·2 = 10: the inverse is [[6, −7], [−2, 4]] / 10
    assert lines[0] == "0.6000 -0.7000 -0.2000 0.4000"
    assert lines[1] == "1.000000 0.000000 2"  # A·A⁻¹ = I; Aᵀ[0][1] = A[1][0]
    assert lines[2] == str(round(math.sqrt(16 + 49 + 4 + 36)))  # through the sheet and back
    # 'H', 1000 = $03E8 little-endian, then −2 as 4 bytes: 7 bytes
    assert lines[3] == "7 72 232 3 254"


# A 1 kg disc (J = 0.005 kg·m²) on a vertical hinge above a heavy base (tests/test_axes.py),
# its motor (Ri 1 Ω, Ki 0.1 N·m/A, gear 1, Vmax 10 V) under a pidspeed controller with
# the script's period, 40 ms, and gains that make the first output easy to work out.
SPINNER = """<robot><solids>
  <cuboid><ID value='Base'/><mass value='50'/><size x='0.4' y='0.4' z='0.1'/>
    <pos x='0' y='0' z='0.05'/></cuboid>
  <cylinder><ID value='Disc'/><mass value='1'/><size x='0.1' y='0.1' z='0.02'/>
    <pos x='0' y='0' z='0.2'/></cylinder>
</solids><articulations><joint>
  <ID value='Spin'/><type value='Hinge'/><connect B1='Disc' B2='Base'/>
  <pos x='0' y='0' z='0.2'/><axis x='0' y='0' z='1'/>
  <motor ri='1' li='0' ki='0.1' vmax='10' imax='100'/><gear ratio='1'/>
  <friction bv='0' fc='0'/><encoder ppr='1000'/>
  <controller mode='pidspeed' kp='0.5' ki='0.1' kd='0.2' kf='0.3' active='0' period='40'/>
</joint></articulations></robot>"""


@pytest.fixture
def spinner(tmp_path: Path) -> scenes.Scene:
    (tmp_path / "scene").mkdir()
    folder = write(tmp_path / "scene", scene__xml="<scene><robot><ID name='S'/>"
                   "<body file='s.xml'/></robot></scene>", s__xml=SPINNER)  # fmt: skip
    return scenes.load(folder)


def test_a_pid_step_response_from_a_script(cache, tmp_path, spinner) -> None:
    script = """
var n: Integer;
procedure Control;
begin
  n := n + 1;
  WriteLn(Format('%.4f %d', [GetAxisU(0, 0), Ord(GetMotorControllerState(0, 0))]));
  if n = 1 then
    SetMotorControllerState(0, 0, True);  // the file has it off, as the RobotFactory AGVs
  SetAxisSpeedRef(0, 0, 5.0);  // reset to 0 before every call, as in SimTwo
end;
"""
    lines = run(cache, tmp_path, script, spinner, 3)
    assert lines[0] == "0.0000 0"
    # the controller's first output, at the end of the first period, from ω = 0:
    # e = 5: u = 0.5·5 + 0.1·5 + 0.2·(5 − 0) + 0.3·5 = 5.5 V
    assert lines[1] == "5.5000 1"
    u2 = float(lines[2].split()[0])
    assert 0 < u2 < 5.5  # the wheel turns: a smaller error


def test_get_axis_pos_wraps_while_the_encoder_counts_on(cache, tmp_path, spinner) -> None:
    script = """
procedure Control;
begin
  SetAxisVoltageRef(0, 0, 10);
  WriteLn(Format('%.6f %d', [GetAxisPos(0, 0), GetAxisOdo(0, 0)]));
end;
"""
    lines = run(cache, tmp_path, script, spinner, 40)
    pos = [float(line.split()[0]) for line in lines]
    counts = [int(line.split()[1]) for line in lines]
    assert all(-math.pi < p <= math.pi for p in pos)  # ODE's hinge angle: (−π, π]
    total = sum(counts)
    assert total > 2000  # more than two turns at 1000 counts a turn
    # the last angle is the counted turns, wrapped, to within a count or two
    turned = total * 2 * math.pi / 1000
    wrapped = math.remainder(turned, 2 * math.pi)
    assert abs(math.remainder(pos[-1] - wrapped, 2 * math.pi)) < 3 * 2 * math.pi / 1000


def test_a_star_from_a_script(cache, tmp_path, probe) -> None:
    script = """
procedure Control;
var p: TPoint;
begin
  ClearAStarMap;
  SetupAStarMap(10, 10, 20, 10, 1);
  CalcAStarPath;
  p := GetAStarPathPoint(5);
  WriteLn(Format('%d %d %d', [GetAStarPathCount, p.x, p.y]));
end;
"""
    assert run(cache, tmp_path, script, probe, 1) == ["11 15 10"]  # the straight row of cells
