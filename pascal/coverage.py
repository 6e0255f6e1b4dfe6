"""Which of SimTwo's script functions the headless host provides, and how (docs/pascal.md).

SimTwo registers its script API in groups (``Editor.pas``), in the order its
``funclist.txt`` lists them. Each name is provided by one of:
- ``sim``: the Python sim (`sim.simtwo_api.SimTwoAPI`), called over the link;
- ``host``: the host's own Pascal units (``pascal/host/*.pas``);
- ``fpc``: Free Pascal's run-time library, which PascalScript's built-ins mirror;
- ``headless``: accepted and compiled, with a headless behaviour (`HEADLESS`);
- ``absent``: not available; a script that calls it fails with the reason (`ABSENT`).
"""

from __future__ import annotations

import functools
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from pascal.build import HOST_DIR
from pascal.funclist import funclist_names

# (group, its first name in funclist.txt): each group runs to the next one's first name.
GROUPS = [
    ("PascalScript built-ins", "Assigned"),
    ("menus (LCL)", "ShortCutToText"),
    ("matrices", "MInit"),
    ("fire", "SetFireScale"),
    ("scene constants", "GetSceneConstant"),
    ("robots, solids and shells", "SetRobotPos"),
    ("canvases", "GetSolidCanvas"),
    ("spray gun", "GetPaintGunMinDist"),
    ("robots, solids and shells", "SetSolidSurfaceFriction"),
    ("sensors", "GetGlobalSensorIndex"),
    ("things", "GetThingIndex"),
    ("robots, solids and shells", "GetShellPos"),
    ("obstacles", "GetObstacleIndex"),
    ("axes", "GetAxisOdo"),
    ("joint way points", "LoadJointWayPoints"),
    ("trails", "SetTrailColor"),
    ("keyboard", "KeyPressed"),
    ("A* path planning", "ClearAStarMap"),
    ("charts", "ChartSeriesAddXY"),
    ("maths and utilities", "arcsin"),
    ("serial port", "ReadComPort"),
    ("UDP", "ReadUDPData"),
    ("sheet", "SetRCValue"),
    ("utilities", "CloseSimTwo"),
    ("sheet", "SetRCBackColor"),
    ("maths and utilities", "RGBToColor"),
    ("UDP buffers", "ClearUDPBuffer"),
    ("Modbus", "getModbusCoil"),
    ("camera", "GetCameraPixel"),
]

# Free Pascal's own, with PascalScript's meaning (the host compiles with SysUtils, Classes,
# Math and Variants in scope).
_FPC_NAMES = """
Assigned IntToStr StrToInt StrToIntDef Copy Pos Delete Insert AnsiUpperCase AnsiLowerCase
UpperCase LowerCase Trim Length SetLength Low High Dec Inc Include Exclude Sin Cos Sqrt Round
Trunc Int Pi Abs StrToFloat FloatToStr StringOfChar VarType StrToInt64 StrToInt64Def SizeOf
arcsin arccos tan Power Log10 LogN Sqr Exp Ln RandG IntToHex Format Now Unassigned Null
VarIsEmpty VarIsNull
"""
FPC = frozenset(_FPC_NAMES.split())

# Accepted headless, with what they do there.
HEADLESS = {
    **dict.fromkeys(
        [
            "SetFireScale",
            "SetFirePosition",
            "StartFire",
            "StopFire",
            "StopSolidFire",
            "StartSolidFire",
        ],
        "no-op: the fire effect is drawn only in SimTwo's viewer",
    ),
    **dict.fromkeys(
        ["GetSolidCanvas", "GetObstacleCanvas"], "a canvas whose drawing calls do nothing"
    ),
    "SolidCanvasClear": "no-op",
    **dict.fromkeys(
        [
            "GetPaintGunMinDist",
            "GetPaintTargetExtents",
            "ResetPaintTargetPaint",
            "SetPaintTargetPaintMode",
            "SetSprayGunOn",
            "SetSprayGunOff",
            "CalculateSprayThicknessHistogram",
            "CalculateAvgSprayThickness",
            "CalculateSDSprayThickness",
            "CalculatePosAvgSprayThickness",
            "CalculatePosSDSprayThickness",
            "CalculatePosMinSprayThickness",
            "CalculateMinSprayThickness",
            "CalculateMaxSprayThickness",
            "CalculateSprayCoverage",
            "GetPaintTargetTriangles",
            "SetResultTrianglesColor",
        ],
        "the spray-paint simulation is not modelled: no-ops, zeros and empty results",
    ),
    **dict.fromkeys(
        ["AddTrailNode", "DelTrailNode", "ClearTrail", "SetTrailColor"],
        "kept and drawn in paths.png",
    ),
    **dict.fromkeys(
        [
            "ChartSeriesAddXY",
            "ChartSeriesClear",
            "ChartSetAxisMinMax",
            "ChartSeriesSetColor",
            "ChartSeriesGetCount",
            "ChartSeriesSetCount",
            "ChartSeriesCreate",
            "ChartSeriesDeleteAll",
        ],
        "kept and drawn in charts.png",
    ),
    "KeyPressed": "keys held as --keys says; else none",
    **dict.fromkeys(
        ["ReadComPort", "WriteComPort"],
        "the port --serial binds (a file or a pseudo-terminal); else empty reads "
        "and one warning; what is written goes to serial_out.txt",
    ),
    **dict.fromkeys(
        ["getModbusCoil", "getModbusInput", "setModbusCoil", "setModbusInput"],
        "bits in memory: no Modbus TCP server is started",
    ),
    "RefreshSheets": "recomputes the sheet's formulas",
    "SetRCBackColor": "kept with the cell",
    "CloseSimTwo": "ends the run after this call",
    "MeshThing": (
        "the thing is drawn with an OBJ or STL mesh; other formats keep its shape, with a warning"
    ),
}

ABSENT = {
    **dict.fromkeys(
        [
            "NewMenu",
            "NewPopupMenu",
            "NewSubMenu",
            "NewItem",
            "NewLine",
        ],
        "LCL menus: there is no window to put them in",
    ),
    "IdispatchInvoke": "COM automation (Windows only)",
}

# Interface names of the host's units that are the link's, not SimTwo's.
LINK_HELPERS = frozenset({"hostrun", "tscriptproc", "matrixtowire", "matrixfromwire",
                        "numbertowire", "wirenumber"})  # fmt: skip
_ROUTINE = re.compile(r"^\s*(?:function|procedure)\s+(\w+)", re.IGNORECASE | re.MULTILINE)
_CONST_OR_TYPE = re.compile(r"^\s*(\w+)\s*=", re.MULTILINE)


@dataclass(frozen=True)
class Entry:
    """One funclist name: its group, who provides it, and a note."""

    name: str
    group: str
    provider: str
    note: str = ""


def _interface(path: Path) -> str:
    text = path.read_text(encoding="latin-1")
    text = re.sub(r"\{.*?\}|\(\*.*?\*\)|//[^\n]*", "", text, flags=re.DOTALL)
    start = re.search(r"^\s*interface\b", text, re.IGNORECASE | re.MULTILINE)
    end = re.search(r"^\s*implementation\b", text, re.IGNORECASE | re.MULTILINE)
    return text[start.end() if start else 0 : end.start() if end else len(text)]


def host_names(host_dir: Path = HOST_DIR) -> frozenset[str]:
    """Names (lower case) the host's units declare for scripts: routines, constants, types
    and variables of their interface sections (SimTwo's registered names)."""
    names: set[str] = set()
    for unit in sorted(host_dir.glob("simtwo*.pas")):
        interface = _interface(unit)
        names.update(m.lower() for m in _ROUTINE.findall(interface))
        names.update(m.lower() for m in _CONST_OR_TYPE.findall(interface))
        for block in re.findall(r"\bvar\b(.*?)(?=\b(?:function|procedure|type|const)\b|$)",
                                interface, re.IGNORECASE | re.DOTALL):  # fmt: skip
            for decl in re.findall(r"([\w\s,]+):", block):
                names.update(n.strip().lower() for n in decl.split(",") if n.strip())
    return frozenset(names - LINK_HELPERS)


def python_names() -> frozenset[str]:
    """The public methods of the Python sim's script API, as spelt there."""
    from sim.simtwo_api import SimTwoAPI

    return frozenset(n for n in dir(SimTwoAPI) if not n.startswith("_"))


def coverage(funclist: Path) -> list[Entry]:
    """Every name of `funclist` (a SimTwo funclist.txt) with its group and provider."""
    names = funclist_names(funclist)
    starts = {first: group for group, first in GROUPS}
    host, python, stubs = host_names(), python_names(), sim_functions()
    out, group = [], GROUPS[0][0]
    for name in names:
        group = starts.get(name, group)
        low = name.lower()
        if name in ABSENT:
            entry = Entry(name, group, "absent", ABSENT[name])
        elif name in stubs:
            # the Dispatcher calls the method of exactly that name
            provider = "sim" if name in python else "missing"
            entry = Entry(name, group, provider, HEADLESS.get(name, ""))
        elif name in HEADLESS and low in host:
            entry = Entry(name, group, "headless", HEADLESS[name])
        elif low in host:
            entry = Entry(name, group, "host")
        elif name in FPC:
            entry = Entry(name, group, "fpc")
        else:
            entry = Entry(name, group, "missing")
        out.append(entry)
    return out


@functools.cache
def sim_functions() -> frozenset[str]:
    """SimTwo's names, as spelt there, of the host's routines that call the sim (their
    bodies use Call or CallProc): what `pascal.dispatch.Dispatcher` answers."""
    text = (HOST_DIR / "simtwohost.pas").read_text(encoding="latin-1")
    impl = text[text.lower().index("\nimplementation") :]
    found = re.findall(r"(?:function|procedure)\s+(\w+)[^;]*(?:\([^)]*\))?[^;]*;\s*begin\s+"
                       r"(?:Result\s*:=\s*Ret\w+\(Call|CallProc)\(", impl)  # fmt: skip
    return frozenset(found)


PROVIDERS = ("sim", "host", "fpc", "headless", "absent")


def markdown(entries: list[Entry]) -> str:
    """The coverage as docs/pascal.md shows it: counts by group, then what each headless or
    absent name (and each of the sim's that differs headless) does."""
    groups: dict[str, Counter[str]] = {}
    for e in entries:
        groups.setdefault(e.group, Counter())[e.provider] += 1
    total: Counter[str] = sum(groups.values(), Counter())
    rows = ["| group | names | " + " | ".join(PROVIDERS) + " |", "|---|--:|" + "--:|" * 5]
    for group, count in groups.items():
        cells = " | ".join(str(count[p] or "") for p in PROVIDERS)
        rows.append(f"| {group} | {count.total()} | {cells} |")
    cells = " | ".join(f"**{total[p]}**" for p in PROVIDERS)
    rows.append(f"| **all** | **{len(entries)}** | {cells} |")
    notes: dict[str, list[str]] = {}
    for e in entries:
        if e.note:
            notes.setdefault(e.note, []).append(e.name)
    rows += ["", "What the *headless* and *absent* names (and the sim's that differ headless) do:",
             ""]  # fmt: skip
    rows += [f"- {', '.join(f'`{n}`' for n in names)}: {note}." for note, names in notes.items()]
    return "\n".join(rows)
