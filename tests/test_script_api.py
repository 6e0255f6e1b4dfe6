"""SimTwo's script API groups the Python sim keeps itself (sheet, trails, charts, keyboard,
serial port, Modbus), the link's conversions, and the funclist coverage."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest

from pascal.build import PascalError
from pascal.coverage import coverage, markdown, sim_functions
from pascal.devices import FilePort, key_codes, parse_keys, parse_presses
from pascal.dispatch import Dispatcher, encode, hex_text
from sim.api.records import TAxisState, TPoint, TPoint3D
from sim.api.sheet import Sheet


@pytest.fixture(scope="module")
def api(bundled):
    from sim.simulator import Sim

    with Sim(bundled, image_size=(64, 48)) as s:
        yield s.api


# --- the sheet (Sheets.pas) ----------------------------------------------------------------


def test_sheet_cells_parse_as_simtwos():
    sheet = Sheet()
    sheet.set(1, 1, "2.5", 0.0)
    sheet.set(1, 2, "=RC(1,1)*4+1", 0.0)  # a formula reading another cell
    sheet.set(2, 1, "[Go]", 0.0)  # a button
    sheet.set(2, 2, "Manual", 0.0)  # text that is no number: value 0
    assert sheet.cell(1, 1).value == 2.5
    assert sheet.cell(1, 2).value == 11.0
    assert sheet.cell(2, 1).button and sheet.cell(2, 1).value == 0
    assert sheet.cell(2, 2).value == 0 and sheet.cell(2, 2).text == "Manual"
    assert sheet.cell(9, 9).text == "" and sheet.cell(9, 9).value == 0  # an unset cell
    sheet.set(1, 1, "3", 0.0)
    assert sheet.cell(1, 2).value == 11.0  # formulas wait for RefreshSheets, as in SimTwo
    sheet.refresh()
    assert sheet.cell(1, 2).value == 13.0
    assert sheet.last_state() == [(1, 1, "3"), (1, 2, "=RC(1,1)*4+1"), (2, 1, "[Go]"),
                                  (2, 2, "Manual")]  # fmt: skip


def test_a_button_press_is_read_once(api):
    api.SetRCValue(3, 3, "[Reset]")
    assert not api.RCButtonPressed(3, 3)
    api.sheet.press(3, 3)
    api.sheet.press(3, 3)
    assert api.RCButtonPressed(3, 3)
    assert not api.RCButtonPressed(3, 3)  # used up, however many clicks
    api.sheet.press(3, 3)
    api.ClearButtons()
    assert not api.RCButtonPressed(3, 3)
    api.SetRCValue(3, 4, "1")  # text, not a button: never pressed
    api.sheet.press(3, 4)
    assert not api.RCButtonPressed(3, 4)


def test_ranges_and_matrices(api):
    api.MatrixToRange(10, 2, np.array([[1.0, 2.0], [3.0, 4.5]]))
    assert api.GetRCText(11, 3) == "4.5"
    assert np.array_equal(api.RangeToMatrix(10, 2, 2, 2), [[1, 2], [3, 4.5]])
    api.MatrixToRangeF(20, 1, np.array([[1 / 3]]), "%.3f")
    assert api.GetRCText(20, 1) == "0.333" and api.GetRCValue(20, 1) == 0.333
    assert api.RangeToMatrix(30, 1, 0, 3).shape == (0, 3)


def test_the_sheet_starts_from_the_scenes_s2sheet(tmp_path):
    path = tmp_path / "Global.S2Sheet"
    path.write_text('<?xml version="1.0"?><sheet><cells><cell r="2" c="3" text="[Serial]"/>'
                    '<cell r="4" c="1" text="7"/></cells></sheet>')  # fmt: skip
    sheet = Sheet()
    sheet.load(str(path))
    assert sheet.cell(2, 3).button and sheet.cell(4, 1).value == 7
    assert sheet.history == []  # what the file held is not the script's doing


# --- trails, charts, keys, serial, Modbus -------------------------------------------------


def test_trails_and_charts_are_kept(api):
    api.ClearTrail(0)
    for i in range(3):
        api.AddTrailNode(0, i * 0.1, 0.0, 0.3)
    api.DelTrailNode(0)
    api.SetTrailColor(0, 0, 255, 0)
    assert api.trails[0].nodes == [(0.1, 0.0, 0.3), (0.2, 0.0, 0.3)]
    assert api.trails[0].color == (0, 255, 0)
    assert api.ChartSeriesCreate(1) == 1
    api.ChartSeriesAddXY(1, 1, 0.5, 2.0)
    assert api.ChartSeriesGetCount(1) == 2 and api.charts[1].series[1] == [(0.5, 2.0)]
    with pytest.raises(Exception, match="AddTrailNode: no trail -1"):
        api.AddTrailNode(-1, 0, 0, 0)


def test_keys_follow_the_timeline(api):
    codes = key_codes()
    assert codes["UP"] == 0x26 and codes["A"] == 0x41  # Windows virtual-key codes
    api.hold_keys(parse_keys([f"{api.time}=UP+LEFT", f"{api.time + 1}="]))
    assert api.KeyPressed(codes["UP"]) and api.KeyPressed(codes["LEFT"])
    assert not api.KeyPressed(codes["DOWN"])
    with pytest.raises(PascalError, match="no key VK_NOPE"):
        parse_keys(["1=NOPE"])
    with pytest.raises(PascalError, match="use T=KEY"):
        parse_keys(["UP"])
    assert parse_presses(["2=11,3", "1.5=4,5"]) == [(1.5, 4, 5), (2.0, 11, 3)]


def test_the_serial_port(bundled, tmp_path, caplog):
    from sim.simulator import Sim

    with Sim(bundled, image_size=(64, 48)) as sim:
        check_serial_port(sim.api, tmp_path, caplog)


def check_serial_port(api, tmp_path, caplog):
    assert api.ReadComPort() == ""  # no port bound: empty, with one warning
    assert api.ReadComPort() == ""
    assert caplog.text.count("none is bound") == 1
    (tmp_path / "rx").write_bytes(b"M000000C8")
    api.serial = FilePort(tmp_path / "rx")
    assert api.ReadComPort() == "M000000C8"
    assert api.ReadComPort() == ""
    api.WriteComPort("R00010002")
    assert bytes(api.serial_out).endswith(b"R00010002")
    api.serial = None


def test_modbus_bits(api):
    assert api.getModbusCoil(3) is False
    api.setModbusCoil(3, True)
    api.setModbusInput(4, True)
    assert api.getModbusCoil(3) and api.getModbusInput(4) and not api.getModbusInput(3)


# --- the link's conversions ---------------------------------------------------------------


def test_the_dispatcher_converts_by_annotation(api):
    d = Dispatcher(api)
    assert d.call("SetRCValue", ["5", "6", hex_text("=2*3")]) == "ret"
    assert d.call("GetRCValue", ["5", "6"]) == "ret 6.0"
    assert d.call("GetRCText", ["5", "6"]) == f"ret {hex_text('=2*3')}"
    matrix = hex_text("2;1;1.5;-2")
    assert d.call("MatrixToRange", ["40", "1", matrix]) == "ret"
    assert api.GetRCValue(41, 1) == -2
    assert d.call("RangeToMatrix", ["40", "1", "2", "1"]) == f"ret {hex_text('2;1;1.5;-2.0')}"
    # errors come back as messages naming the function; nothing but SimTwo's names is called
    assert d.call("GetRobotX", ["9"]).startswith("err ")
    assert bytes.fromhex(d.call("__init__", []).split()[1]).decode().startswith("__init__")
    assert d.call("GetRCValue", ["1"]).startswith("err ")


def test_every_function_the_host_stubs_call_is_answered(api):
    d = Dispatcher(api)
    names = sim_functions()
    assert len(names) > 170 and {"setModbusCoil", "GetSolidPos", "SetRCValue"} <= names
    for name in names:
        d._method(name)  # resolves, with a conversion for each argument
    assert d.call("setModbusCoil", ["7", "1"]) == "ret"  # SimTwo's lower-case names too
    assert d.call("getModbusCoil", ["7"]) == "ret 1"
    assert d.call("hold_keys", ["-"]).startswith("err ")  # not one of SimTwo's


def test_records_and_matrices_encode_in_simtwos_order():
    assert encode(TPoint3D(1.0, -2.0, 0.5)) == ["1.0", "-2.0", "0.5"]
    assert encode(TAxisState(0.1, 0.2, 0.3, 12.0, -1.0)) == ["0.1", "0.2", "0.3", "12.0", "-1.0"]
    assert encode(True) == ["1"] and encode(7) == ["7"] and encode("") == ["-"]
    assert encode(np.eye(2)) == [hex_text("2;2;1.0;0.0;0.0;1.0")]
    assert encode(float("nan")) == ["nan"]


# --- coverage -------------------------------------------------------------------------------


def test_every_funclist_name_is_provided_or_listed(simtwo_scenes: Path):
    entries = coverage(simtwo_scenes / "RobotFactoryPro2022" / "funclist.txt")
    assert len(entries) == 380
    missing = [e.name for e in entries if e.provider == "missing"]
    assert missing == []
    for e in entries:
        if e.provider in ("headless", "absent"):
            assert e.note, e.name  # each says what it does headless
    docs = (Path(__file__).resolve().parents[1] / "docs" / "pascal.md").read_text()
    assert markdown(entries) in docs  # the table there is this one
    # every scene's list is covered (older SimTwo versions list fewer)
    for folder in ("CartPole", "RobotFactoryLite2022", "base", "default"):
        assert not [e.name for e in coverage(simtwo_scenes / folder / "funclist.txt")
                    if e.provider == "missing"], folder  # fmt: skip


# --- A* path planning (PathFinder.pas, AStar.pas) -------------------------------------------


def _optimal(blocked: set[tuple[int, int]], start, target) -> int:
    """The least cost (1/65536 units) from start to target, by a plain Dijkstra."""
    import heapq

    from sim.api.planning import NEIGHBOURS, SIZE

    best = {start: 0}
    queue = [(0, start)]
    while queue:
        g, cell = heapq.heappop(queue)
        if cell == target:
            return g
        for dx, dy, step in NEIGHBOURS:
            nxt = (cell[0] + dx, cell[1] + dy)
            inside = 0 < nxt[0] < SIZE - 1 and 0 < nxt[1] < SIZE - 1
            if inside and nxt not in blocked and g + step < best.get(nxt, 1 << 60):
                best[nxt] = g + step
                heapq.heappush(queue, (g + step, nxt))
    raise AssertionError("unreachable")


def test_astar_finds_a_shortest_path_round_a_wall(api):
    from sim.api.planning import DIAGONAL, FIXED, NEIGHBOURS

    api.ClearAStarMap()
    api.SetupAStarMap(10, 10, 20, 10, 1.0)
    api.CalcAStarPath()
    # nothing in the way: the straight row of 11 cells
    assert api.GetAStarPathCount() == 11
    assert [api.GetAStarPathPoint(i) for i in (0, 5, 10, 99)] == [
        TPoint(10, 10), TPoint(15, 10), TPoint(20, 10), TPoint(20, 10)]  # fmt: skip
    api.ClearAStarMap()
    api.AddAStarObstacleRect(15, 4, 15, 16)  # a wall across the row, x = 15, y = 4..16
    api.SetupAStarMap(10, 10, 20, 10, 1.0)
    api.CalcAStarPath()
    path = [api.GetAStarPathPoint(i) for i in range(api.GetAStarPathCount())]
    assert (path[0], path[-1]) == (TPoint(10, 10), TPoint(20, 10))
    blocked = {(15, y) for y in range(4, 17)}
    steps = {(dx, dy): cost for dx, dy, cost in NEIGHBOURS}
    cost = 0
    for a, b in itertools.pairwise(path):
        assert (b.x, b.y) not in blocked
        cost += steps[(b.x - a.x, b.y - a.y)]  # every step to one of the 8 neighbours
    assert cost == _optimal(blocked, (10, 10), (20, 10))
    # by hand: round the wall's end at (15, 17) (or (15, 3)): 5 diagonals and 2 straight steps
    # from (10, 10) up to it, as many down to (20, 10)
    assert cost == 10 * DIAGONAL + 4 * FIXED


def test_astar_moves_a_blocked_target_and_says_when_there_is_no_path(api):
    from sim.api.planning import TPoint as Point

    api.ClearAStarMap()
    api.AddAStarObstacleCircle(30.0, 30.0, 3.0)
    assert api.astar.state[30, 30] == 1 and api.astar.state[30, 32] == 1
    api.SetupAStarMap(20, 30, 30, 30, 0.0)
    api.CalcAStarPath()
    end = api.GetAStarPathPoint(api.GetAStarPathCount() - 1)
    assert end != Point(30, 30) and api.astar.state[end.x, end.y] != 1  # the nearest free cell
    api.ClearAStarMap()
    api.AddAStarObstacleRect(40, 1, 40, 126)  # a wall from border to border
    api.SetupAStarMap(20, 30, 60, 30, 0.0)
    api.CalcAStarPath()
    assert api.GetAStarPathCount() == 0
    with pytest.raises(Exception, match="GetAStarPathPoint: no point 0"):
        api.GetAStarPathPoint(0)
    with pytest.raises(Exception, match="outside the 128 × 128 grid"):
        api.AddAStarObstacleRect(120, 0, 130, 0)
