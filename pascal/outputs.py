"""What ``pascal run`` writes: the run's trajectory, paths and summary (`sim.report`), and
what the script kept in SimTwo's windows: its WriteLn lines, its sheet, its charts and what
it wrote to the serial port."""

from __future__ import annotations

import csv
from pathlib import Path

from pascal.run import ScriptRun
from scenes import Scene
from sim.report import summary_text, write_outputs
from sim.simtwo_api import SimTwoAPI


def write_script_outputs(run: ScriptRun, api: SimTwoAPI, scene: Scene, script: Path,
                         out: Path) -> str:  # fmt: skip
    """trajectory.csv, paths.png, summary.md/.json, script.log, sheet.csv, and charts.png and
    serial_out.txt when there is something to show; returns the summary's text."""
    rate = run.periods / run.wall_s if run.wall_s else 0.0
    sim_s = run.periods * api.ScriptPeriod()
    facts = (f"Script: {script.name}; {run.periods} Control calls at {rate:.1f} per second "
             f"({sim_s / run.wall_s if run.wall_s else 0:.1f}× real time); calls of the "
             f"sim's functions: {run.calls}; queries to the bridge: {run.queries}, answered "
             f"with an estimate: {run.answered}; replies waited for in vain: "
             f"{run.waited_in_vain}.")  # fmt: skip
    if run.error:
        facts += f" The script stopped: {run.error}"
    cells = api.sheet.last_state()
    trails = [([(x, y) for x, y, _ in t.nodes], t.color) for t in api.trails.values()]
    summary = write_outputs(run.trajectory, scene, out,
                            {"script": str(script), "facts": facts, "error": run.error,
                             "control_calls": run.periods, "calls_per_s": rate,
                             "real_time_factor": sim_s / run.wall_s if run.wall_s else 0.0,
                             "api_calls": run.calls, "queries": run.queries,
                             "answered": run.answered, "waited_in_vain": run.waited_in_vain,
                             "sheet": [{"row": r, "col": c, "text": t} for r, c, t in cells]},
                            trails=trails, notes=_sheet_markdown(cells))  # fmt: skip
    (out / "script.log").write_text("".join(f"{t:.3f}\t{line}\n" for t, line in run.log))
    with (out / "sheet.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "row", "col", "text"])
        w.writerows((f"{t:.3f}", r, c, text) for t, r, c, text in api.sheet.history)
    if api.serial_out:
        (out / "serial_out.txt").write_bytes(bytes(api.serial_out))
    if any(any(series) for chart in api.charts.values() for series in chart.series):
        _plot_charts(api, out / "charts.png")
    return summary_text(run.trajectory, summary)


def _sheet_markdown(cells: list[tuple[int, int, str]]) -> str:
    if not cells:
        return "The script left the sheet empty."
    lines = ["## The sheet at the end", "", "| row | col | text |", "|--:|--:|---|"]
    bar = "\\|"  # a | inside a table cell
    lines += [f"| {r} | {c} | {text.replace('|', bar)} |" for r, c, text in cells]
    return "\n".join(lines)


def _plot_charts(api: SimTwoAPI, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    charts = sorted(api.charts.items())
    fig, axes = plt.subplots(len(charts), 1, figsize=(8, 3 * len(charts)), squeeze=False)
    for ax, (index, chart) in zip(axes[:, 0], charts, strict=True):
        for s, points in enumerate(chart.series):
            if points:
                colour = chart.colors.get(s)
                rgb = None if colour is None else tuple(((colour >> k) & 255) / 255
                                                        for k in (0, 8, 16))  # fmt: skip
                ax.plot([p[0] for p in points], [p[1] for p in points], color=rgb,
                        label=f"series {s}")  # fmt: skip
        if chart.limits is not None:
            ax.set_xlim(chart.limits[0], chart.limits[1])
            ax.set_ylim(chart.limits[2], chart.limits[3])
        ax.set_title(f"chart {index}", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
