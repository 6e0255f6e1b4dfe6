"""Rendering and timing settings of a scene folder: params.cfg and config_Params.ini."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from scenes.errors import SceneWarning
from scenes.model import Environment
from scenes.xmlfiles import resolve_file


def read_environment(folder: Path, warnings: list[SceneWarning]) -> Environment:
    """The scene's light, floor colour, shadows, sky, script period and physics step.

    params.cfg holds tab-separated rows such as ``Light.Position  -1.2  -2.6  7.5``;
    config_Params.ini holds ``Key=Value`` lines of SimTwo's Config window. Missing files
    leave SimTwo's form defaults.
    """
    env = Environment()
    values: dict = {}
    cfg = resolve_file(folder, "params.cfg")
    if cfg is not None:
        for number, line in enumerate(cfg.read_text(errors="replace").splitlines(), 1):
            cells = [c.strip() for c in line.split("\t") if c.strip()]
            if len(cells) < 2 or cells[0] not in ("Light.Position", "Floor.Diffuse.Color"):
                continue
            try:
                numbers = tuple(float(c) for c in cells[1:4])
                if not all(math.isfinite(v) for v in numbers):
                    raise ValueError("not finite")
                if cells[0] == "Light.Position" and not any(numbers):
                    raise ValueError("the light cannot sit at the origin")
            except ValueError:
                warnings.append(
                    SceneWarning(
                        "expression", f"{cells[0]}: expected three numbers", cfg.name, number
                    )
                )
                continue
            if len(numbers) == 3:
                key = "light_position" if cells[0] == "Light.Position" else "floor_color"
                values[key] = numbers
    ini = resolve_file(folder, "config_Params.ini")
    if ini is not None:
        keys = {}
        for line in ini.read_text(errors="replace").splitlines():
            if "=" in line:
                k, v = line.split("=", 1)
                keys[k.strip()] = v.strip()
        flags = {"shadows": "CBShadows_Checked", "sky_dome": "CBSkyDome_Checked"}
        for field_name, key in flags.items():
            if key in keys:
                values[field_name] = keys[key] == "1"
        numbers = {
            "script_period": ("EditScriptPeriod_Text", 1e-3),
            "physics_dt": ("EditOde_dt_Text", 1e-3),
            "udp_port": ("EditUDPPort_Text", None),
        }
        for field_name, (key, unit) in numbers.items():
            try:
                if key in keys:
                    raw = float(keys[key])
                    if not math.isfinite(raw) or raw <= 0:
                        raise ValueError("expected a positive number")
                    values[field_name] = int(raw) if unit is None else raw * unit
            except ValueError:
                warnings.append(
                    SceneWarning("expression", f"{key}={keys[key]!r} is not a number", ini.name)
                )
    return replace(env, **values)
