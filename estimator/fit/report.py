"""A fit's report.md in the model directory: the off-grid accuracy against the paper's, the
plan against what each stage took, and the learning curves of every stage as one plot."""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import TYPE_CHECKING

from scenes.cliargs import duration_text

if TYPE_CHECKING:
    from estimator.fit.run import FitRequest
    from estimator.fit.state import FitState

# The paper's whole-field figures (Table 1: VGG16, 1 cm grid; its test split), in mm and °.
PAPER = {"x": 10.0, "y": 7.0, "theta": 6.05}


def fit_curves(data: Path, stage_names: list[str]) -> list[dict]:
    """Every training stage's epochs as one run of curves: ``stage`` is the stage's name and
    ``epoch`` counts on from the stage before (train_log.csv's columns otherwise)."""
    from estimator.fit.run import STAGES
    from estimator.training.curves import TRAIN_LOG, read_train_log

    rows, offset = [], 0
    for name in stage_names:
        path = data / STAGES / name / TRAIN_LOG
        if not path.is_file():
            continue
        stage = read_train_log(path)
        rows += [{**r, "stage": name, "epoch": r["epoch"] + offset} for r in stage]
        offset += len(stage)
    return rows


def write_fit_report(request: FitRequest, state: FitState, out: Path) -> Path:
    """Write report.md, training.png and train_log.csv (all stages) into `out`."""
    from estimator.evaluation.plots import plot_training
    from estimator.evaluation.report import TRAINING_PNG
    from estimator.fit.run import EVALUATION
    from estimator.training.curves import TRAIN_LOG, write_train_log

    plan, done = state.plan, state.done
    trains = [s.name for s in plan.stages if s.kind == "train"]
    curves = fit_curves(request.data, trains)
    if curves:
        write_train_log(out / TRAIN_LOG, curves)
        plot_training(curves, out / TRAINING_PNG)
    m = done["evaluate"]["offgrid"]
    cal = plan.calibration
    region = " ".join(f"{v:g}" for v in request.region) if request.region else None
    lines = [
        f"# Pose model fitted to {Path(request.scene).name}",
        "",
        f"`simtwo-bridge fit {request.scene}"
        + (f" --region {region}" if region else "")
        + f" --budget {duration_text(plan.budget_s).replace(' ', '')} --seed {request.seed}`,"
        f" finished {datetime.date.today().isoformat()}: {duration_text(state.elapsed)} of wall"
        f" time (budget {duration_text(plan.budget_s)}) in {state.runs} run"
        f"{'s' * (state.runs != 1)}, on {cal.device} with {cal.workers} render "
        f"worker{'s' * (cal.workers != 1)} ({cal.renderer}).",
        "",
        f"## Off the grid: {m['n']} random poses at rest that no stage saw",
        "",
        "| | MAE x [mm] | MAE y [mm] | MAE θ [°] | RMSE x / y [mm] | median / p95 position [mm] |",
        "|---|--:|--:|--:|--:|--:|",
        f"| this model | {m['x.mae'] * 1e3:.1f} | {m['y.mae'] * 1e3:.1f} | {m['theta.mae']:.2f} "
        f"| {m['x.rmse'] * 1e3:.1f} / {m['y.rmse'] * 1e3:.1f} "
        f"| {m['p50_pos_m'] * 1e3:.1f} / {m['p95_pos_m'] * 1e3:.1f} |",
        f"| the paper, whole field (Table 1) | {PAPER['x']:.1f} | {PAPER['y']:.1f} "
        f"| {PAPER['theta']:.2f} | 21.1 / 14.2 | |",
        "",
        f"Per-image errors and plots: [{EVALUATION}/report.md]({EVALUATION}/report.md).",
        "",
        "## The plan, and what each stage took",
        "",
        "| stage | what | planned | took | result |",
        "|---|---|--:|--:|---|",
    ]
    previous = 0.0
    for s in plan.stages:
        facts = done.get(s.name, {})
        at = facts.get("finished_at_s")
        took = duration_text(at - previous) if at is not None else "—"
        previous = at if at is not None else previous
        lines.append(f"| {s.name} | {s.describe()} | {duration_text(s.seconds)} | {took} "
                     f"| {_result(s.kind, facts)} |")  # fmt: skip
    lines += [
        "",
        f"Calibration ({duration_text(cal.seconds)}): renders {1 / cal.render_s:.0f} images/s"
        + "".join(
            f"; {k} fine-tuned block{'s' * (k > 1)}: features {cal.features_s[k] * 1e3:.1f} ms, "
            f"an epoch {cal.epoch_s[k] * 1e3:.2f} ms an image"
            for k in sorted(cal.epoch_s)
        )
        + '. "took" counts from the end of the stage before, so a stage that continued in a '
        "later run includes the time between.",
        "",
    ]
    if curves:
        lines += ["## Learning curves", "", f"![training curves]({TRAINING_PNG})", ""]
    lines += [
        "## Using it",
        "",
        "```",
        f"simtwo-bridge evaluate {out} DATASET",
        f"simtwo-bridge serve {request.scene} --model {out}",
        f"simtwo-bridge sim {request.scene} --model {out} --route ROUTE.toml",
        f"simtwo-bridge export {out} --onnx pose.onnx",
        "```",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def _result(kind: str, facts: dict) -> str:
    if not facts:
        return ""
    if kind == "collect":
        usable = facts["images"] - facts["ambiguous"]
        return f"{facts['images']:,} images, {usable:,} with a marker"
    if kind == "train":
        t = facts["test"]
        return (f"{facts['epochs']} epochs; test split {t['x.mae'] * 1e3:.1f} / "
                f"{t['y.mae'] * 1e3:.1f} mm, {t['theta.mae']:.2f}°")  # fmt: skip
    return f"{facts['images']:,} images"
