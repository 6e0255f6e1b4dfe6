"""The comparison's report: its rows, the paper's reported figures, the tables of
comparison.md and the robustness plot."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from estimator.metrics import PoseMetrics, summarize

# The paper's figures (Table 1, whole field, 3 runs; its reference [2]'s random forest, which
# it quotes without spread or RMSE), in m and degrees.
REPORTED = {
    "paper: CNN (VGG16), Table 1": {
        "x.mae": (0.0100, 0.0029), "y.mae": (0.0070, 0.0017), "theta.mae": (6.05, 2.72),
        "x.rmse": (0.0211, 0.0091), "y.rmse": (0.0142, 0.0028), "theta.rmse": (11.79, 5.05),
    },
    "paper: random forest [2]": {"x.mae": (0.007, None), "y.mae": (0.006, None),
                                 "theta.mae": (3.05, None)},
}  # fmt: skip


@dataclass
class MethodRow:
    """One method's results: metrics per split over the images it answered, and the share
    of test images it answered, per split; inference ms per image (from RGB) and size (MB)."""

    name: str
    source: str  # "measured", "reported" or "not measured"
    runs: list[PoseMetrics] = field(default_factory=list)
    answered: list[float] = field(default_factory=list)
    ms: float | None = None
    mb: float | None = None
    note: str = ""
    reported: dict[str, tuple[float, float | None]] | None = None

    def stat(self, key: str) -> tuple[float, float | None]:
        if self.reported is not None:
            return self.reported.get(key, (math.nan, None))
        if not self.runs:
            return math.nan, None
        s = summarize(self.runs)
        m, sd = s.stat(key)
        return m, (sd if len(self.runs) > 1 else None)


def plot_robustness(robustness: dict, path: str | Path) -> Path:
    """Mean position error per perturbation and method (over the images answered with and
    without it), as grouped bars (log scale), with the share of images answered printed where
    it is under 100 %."""
    names = list(robustness)
    methods = list(dict.fromkeys(m for v in robustness.values() for m in v))
    fig = Figure(figsize=(max(8.0, 0.75 * len(names)), 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(methods))
    for j, m in enumerate(methods):
        xs = [i + (j - (len(methods) - 1) / 2) * width for i in range(len(names))]
        ys = [robustness[n].get(m, {}).get("pos_mm", math.nan) for n in names]
        ax.bar(xs, ys, width, label=m)
        for x, n in zip(xs, names, strict=True):
            share = robustness[n].get(m, {}).get("answered")
            if share is not None and share < 0.995:
                ax.text(x, 1.02, f"{share:.0%}", rotation=90, ha="center", va="bottom",
                        fontsize=6, transform=ax.get_xaxis_transform())  # fmt: skip
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(ScalarFormatter())
    ax.yaxis.set_minor_formatter(ScalarFormatter())
    ax.set_xticks(range(len(names)), names, rotation=40, ha="right", fontsize=8)
    ax.set_ylabel("mean position error [mm]")
    ax.set_title("Robustness: position error under perturbations (share answered above)",
                 pad=38)  # fmt: skip
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left")
    fig.savefig(path, dpi=110)
    return Path(path)


# --- the report ----------------------------------------------------------------------------

_COLS = [("x.mae", 1000, 1), ("y.mae", 1000, 1), ("theta.mae", 1, 2), ("x.rmse", 1000, 1),
         ("y.rmse", 1000, 1), ("theta.rmse", 1, 2), ("x.nrmse", 1, 3), ("y.nrmse", 1, 3),
         ("theta.nrmse", 1, 3), ("x.r2", 1, 3), ("y.r2", 1, 3), ("theta.r2", 1, 3)]  # fmt: skip
_HEAD = ["MAE x [mm]", "MAE y [mm]", "MAE θ [°]", "RMSE x [mm]", "RMSE y [mm]", "RMSE θ [°]",
         "NRMSE x", "NRMSE y", "NRMSE θ", "R² x", "R² y", "R² θ"]  # fmt: skip


def _cell(m: float, s: float | None, scale: float, d: int) -> str:
    if m is None or not math.isfinite(m):
        return ""
    text = f"{m * scale:.{d}f}"
    return text if s is None or not math.isfinite(s) else f"{text} ± {s * scale:.{d}f}"


def methods_table(rows: list[MethodRow]) -> str:
    """The comparison in the layout of the paper's Table 1, a row per method (Markdown)."""
    head = ["method", "source", "splits", *_HEAD, "answered", "ms / image", "size [MB]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join([":--"] * 3 + ["--:"] * 15) + "|"]
    for r in rows:
        cells = [_cell(*r.stat(k), scale, d) for k, scale, d in _COLS]
        answered = f"{np.mean(r.answered):.1%}" if r.answered else ""
        ms = f"{r.ms:.1f}" if r.ms is not None else ""
        mb = f"{r.mb:.2f}" if r.mb is not None else ""
        splits = str(len(r.runs)) if r.runs else ""
        source = r.source if not r.note else f"{r.source}: {r.note}"
        lines.append("| " + " | ".join([r.name, source, splits, *cells, answered, ms, mb]) + " |")
    return "\n".join(lines)


def report_text(content: dict, rows: list[MethodRow]) -> str:
    lines = [
        "# Pose methods compared",
        "",
        f"Dataset {content['dataset']}: {content['images']} usable images, "
        f"{content['image_size'][0]}×{content['image_size'][1]} px, robot {content['attitude']}; "
        f"test parts of {', '.join(map(str, content['splits']))} images. Metrics over the images "
        "each method answered (mean ± std over the splits it ran); x, y in mm, θ in degrees, "
        "on the circle.",
        "",
        methods_table(rows),
        "",
    ]
    common = content["common"]
    if common["methods"]:
        lines += [f"## On the {common['images']} of {common['of']} first-split test images "
                  "every method answered", "", _small_table(common["methods"]), ""]  # fmt: skip
    for name, h in content["heldout"].items():
        scored = {m: v["metrics"] for m, v in h["methods"].items() if v["metrics"]}
        shares = {m: v["answered"] for m, v in h["methods"].items()}
        lines += [f"## Off-grid: {name} ({h['images']} images)", "",
                  _small_table(scored, shares), ""]  # fmt: skip
    lines += ["## Robustness", "", robustness_table(content["robustness"]), "",
              "![robustness](robustness.png)", ""]  # fmt: skip
    return "\n".join(lines)


def _small_table(metrics: dict[str, dict], answered: dict[str, float] | None = None) -> str:
    head = ["method", "MAE x [mm]", "MAE y [mm]", "MAE θ [°]", "RMSE x [mm]", "RMSE y [mm]",
            "RMSE θ [°]", "p50 / p95 position [mm]", "answered"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|:--|" + "--:|" * (len(head) - 1)]
    for name, m in metrics.items():
        x, y, t = m["x"], m["y"], m["theta"]
        share = f"{answered[name]:.1%}" if answered else ""
        lines.append(
            f"| {name} | {x['mae'] * 1000:.1f} | {y['mae'] * 1000:.1f} | {t['mae']:.2f} | "
            f"{x['rmse'] * 1000:.1f} | {y['rmse'] * 1000:.1f} | {t['rmse']:.2f} | "
            f"{m['p50_pos_m'] * 1000:.1f} / {m['p95_pos_m'] * 1000:.1f} | {share} |"
        )
    return "\n".join(lines)


def robustness_table(robustness: dict) -> str:
    """Mean position error (mm) with its growth over the clean images, mean |θ error| (°),
    both over the images answered with and without the perturbation, and the share answered,
    per perturbation and method."""
    methods = list(dict.fromkeys(m for v in robustness.values() for m in v))
    clean = robustness.get("clean", {})
    lines = ["| perturbation | " + " | ".join(methods) + " |",
             "|:--|" + "--:|" * len(methods)]  # fmt: skip
    for name, per in robustness.items():
        cells = []
        for m in methods:
            e = per.get(m)
            if e is None:
                cells.append("")
                continue
            if e["pos_mm"] is None:  # it answered none of these images (NaN in the JSON)
                cells.append(f"no pose, {e['answered']:.0%}")
                continue
            base = clean.get(m, {}).get("pos_mm")
            growth = e["pos_mm"] / base if base and math.isfinite(e["pos_mm"]) else math.nan
            g = f" (×{growth:.2f})" if name != "clean" and math.isfinite(growth) else ""
            cells.append(f"{e['pos_mm']:.1f} mm{g}, {e['theta_deg']:.2f}°, {e['answered']:.0%}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def row_json(r: MethodRow) -> dict[str, Any]:
    keys = [k for k, _, _ in _COLS]
    return {"name": r.name, "source": r.source, "note": r.note, "splits": len(r.runs),
            "answered": r.answered, "ms": r.ms, "mb": r.mb,
            "stats": {k: r.stat(k) for k in keys}}  # fmt: skip
