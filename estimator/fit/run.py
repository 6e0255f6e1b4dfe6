"""Running a fit: its plan's stages one after the other, each kept once done.

A collection resumes by itself (`collect`); a training stage continues from its last
epoch's checkpoint (`train(checkpoint=...)`); a stage recorded in fit.json is not run
again. So the same command, rerun after Ctrl-C, SIGTERM, a killed process or a full disk,
continues where the fit stopped.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimator.fit.plan import FIXED_S, SPLIT, FitPlan, Stage, make_plan, plan_text
from estimator.fit.state import FIT_JSON, FitError, FitOptions, FitState, resume_or_start
from scenes.cliargs import duration_text

STAGES = "stages"
CHECKPOINT = "checkpoint.pt"
EVALUATION = "eval-offgrid"  # the off-grid evaluation's report, in the model directory
# What of the last stage's directory the model directory takes: the model itself and its
# training's report; not the checkpoint (gone once the stage is done) nor the stage's
# evaluations.
_MODEL_FILES = ("weights.pt", "model.json", "split.json", "metrics.json", "train_log.csv")


class FitInterrupted(Exception):
    """Ctrl-C or SIGTERM stopped the fit; what is done is kept for the rerun."""


@dataclass
class FitRequest:
    """What ``simtwo-bridge fit`` is asked: the scene folder, the model directory to write,
    the data folder for renders and stages, the budget in seconds, the seed, a region (x0,
    y0, x1, y1) m or None for the whole field, the torch device, render workers, the
    renderer ("auto": the faster of those that load here, timed)."""

    scene: Path
    out: Path
    data: Path
    budget_s: float
    seed: int = 0
    region: tuple[float, float, float, float] | None = None
    device: str = "auto"
    workers: int | None = None
    renderer: str = "auto"
    progress: bool = True
    log: Callable[[str], None] = print


@dataclass
class FitResult:
    """A finished fit: its model directory, the off-grid metrics (`PoseMetrics.flat`: m and
    degrees), what each stage did in this run, the wall time of all runs, the plan."""

    model_dir: Path
    offgrid: dict[str, float]
    stages: list[dict[str, Any]]
    elapsed_s: float
    plan: FitPlan
    resumed: bool
    state: FitState = field(repr=False)


def renderers(choice: str) -> tuple[str, ...]:
    """The renderers a fit times for `choice` (``auto``, or one of `scenes.camera.RENDERERS`)."""
    from scenes.camera import RENDERERS

    return tuple(RENDERERS) if choice == "auto" else (choice,)


def default_data(out: Path) -> Path:
    """The data folder of a fit writing `out`: beside it, ``<out>-data``."""
    return out.with_name(out.name + "-data")


def run_fit(request: FitRequest) -> FitResult:
    """Fit a pose model to `request.scene` within `request.budget_s` (see the module)."""
    import scenes
    from estimator.data.dataset import DatasetError
    from estimator.fit.calibrate import calibrate

    log = request.log
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise RuntimeError("fit runs in one process (its renders would be made once per rank): "
                           "to spread a fit over a cluster, render with collect --shard and "
                           "train under torchrun (docs/estimator.md)")  # fmt: skip
    scene = scenes.load(request.scene, markers=False)
    if scene.camera is None:
        raise DatasetError(f"{request.scene}: the scene has no robot camera to fit a model to")
    options = FitOptions(str(Path(request.scene).resolve()), scene.content_hash,
                         request.budget_s, request.seed, request.region)  # fmt: skip
    _check_out(request.out, request.data)

    def new_plan() -> FitPlan:
        log("calibrating: timing renders, feature extraction and training steps here")
        cal = calibrate(request.scene, request.region, device=request.device,
                        workers=request.workers, renderers=renderers(request.renderer),
                        log=log)  # fmt: skip
        return make_plan(request.budget_s, cal, request.seed)

    state, resumed = resume_or_start(request.data, options, new_plan)
    if not resumed:
        state.elapsed_s += state.plan.calibration.seconds
    plan = state.plan
    log(plan_text(plan))
    if resumed:
        log(f"continuing the fit in {request.data}: {duration_text(state.elapsed_s)} spent so "
            f"far over {state.runs - 1} run{'s' * (state.runs > 2)}")  # fmt: skip
    stages = []
    try:
        with state.saved_every():
            _run_stages(request, state, stages)
    except KeyboardInterrupt:
        state.save()
        raise FitInterrupted(
            f"interrupted after {duration_text(state.elapsed)}: what is done is kept in "
            f"{request.data}; rerun the same command to continue"
        ) from None
    offgrid = state.done["evaluate"]["offgrid"]
    _write_model(request, state, stages)
    return FitResult(request.out, offgrid, stages, state.elapsed, plan, resumed, state)


def _run_stages(request: FitRequest, state: FitState, stages: list[dict]) -> None:
    """Run the plan's stages not yet done, recording each in `state` and `stages`."""
    log, plan = request.log, state.plan
    for i, stage in enumerate(plan.stages, 1):
        if stage.name in state.done:
            log(f"[{i}/{len(plan.stages)}] {stage.name}: done, kept")
            stages.append({"name": stage.name, "kept": True})
            continue
        left = FIXED_S + sum(s.seconds for s in plan.stages[i - 1 :] if s.name not in state.done)
        log(f"[{i}/{len(plan.stages)}] {stage.describe()}: about "
            f"{duration_text(stage.seconds)} (fit {duration_text(state.elapsed)} in, "
            f"about {duration_text(left)} left)")  # fmt: skip
        facts = _run_stage(stage, request, state)
        state.finish(stage.name, **facts)
        stages.append({"name": stage.name, "kept": False, **facts})


def _check_out(out: Path, data: Path) -> None:
    """FitError unless `out` is new, empty, or this fit's own model directory."""
    if out.resolve() == data.resolve():
        raise FitError(f"--data {data}: the data folder must not be the model directory")
    if not out.is_dir() or not any(out.iterdir()):
        return
    mine = out / FIT_JSON
    if not mine.is_file():
        raise FitError(f"{out}: not empty and not a fit's model directory; choose another --out")


def _run_stage(stage: Stage, request: FitRequest, state: FitState) -> dict[str, Any]:
    if stage.kind == "collect":
        return _collect(stage, request, state)
    if stage.kind == "train":
        return _train(stage, request, state)
    return _evaluate(request, state)


def _collect(stage: Stage, request: FitRequest, state: FitState) -> dict[str, Any]:
    import scenes
    from estimator.data.collect import collect
    from estimator.data.freespace import free_space
    from estimator.data.sampling import make_spec

    scene = scenes.load(request.scene, markers=False)
    spec = make_spec(free_space(scene, scene.camera.robot), region=request.region,
                     random=stage.images, seed=stage.seed)  # fmt: skip
    result = collect(request.scene, request.data / stage.name, spec, workers=request.workers,
                     renderer=state.plan.calibration.renderer, attitude="rest",
                     progress=request.progress)  # fmt: skip
    return {"images": result.images, "rendered": result.rendered, "ambiguous": result.ambiguous,
            "seconds": round(result.seconds, 1)}  # fmt: skip


def _train(stage: Stage, request: FitRequest, state: FitState) -> dict[str, Any]:
    from estimator.evaluation.results import save_training
    from estimator.training.curves import TRAIN_LOG
    from estimator.training.request import requested_config
    from estimator.training.train import stopped_by_signals, train

    folder = request.data / STAGES / stage.name
    options = {"tail_blocks": stage.blocks, "max_epochs": stage.epochs, "lr": stage.lr,
               "schedule": "cosine", "early_stop": stage.epochs, "repeats": 1,
               "seed": request.seed, "batch_size": state.plan.batch_size,
               "split": SPLIT}  # fmt: skip
    if stage.init is None:
        config = requested_config("default", **options)
    else:
        config = requested_config(None, request.data / STAGES / stage.init, **options)
    with stopped_by_signals():
        result = train(request.data / "renders", config, progress=request.progress,
                       log=request.log, curves=folder / TRAIN_LOG, device=request.device,
                       checkpoint=folder / CHECKPOINT)  # fmt: skip
    if result.interrupted:
        raise KeyboardInterrupt
    save_training(result, folder, progress=request.progress)
    (folder / CHECKPOINT).unlink(missing_ok=True)
    m = result.repetitions[0].metrics
    fit = result.repetitions[0].fits[-1]
    return {"epochs": len(result.curves), "resumed_at": result.resumed_epochs,
            "seconds": round(fit.seconds, 1), "test": _flat(m)}  # fmt: skip


def _evaluate(request: FitRequest, state: FitState) -> dict[str, Any]:
    from estimator.evaluation.evaluate import evaluate

    last = [s for s in state.plan.stages if s.kind == "train"][-1]
    model = request.data / STAGES / last.name
    evals, _ = evaluate(model, [request.data / "offgrid"], request.data / STAGES / EVALUATION,
                        progress=request.progress, device=request.device)  # fmt: skip
    return {"offgrid": _flat(evals[0].metrics), "images": len(evals[0].files)}


def _flat(metrics) -> dict[str, float]:
    return {k: float(v) for k, v in metrics.flat().items()} | {"n": int(metrics.n)}


def _write_model(request: FitRequest, state: FitState, stages: list[dict]) -> None:
    """The model directory: the last training stage's model, the off-grid evaluation, the
    fit's curves, report and record."""
    from estimator.fit.report import write_fit_report

    last = [s for s in state.plan.stages if s.kind == "train"][-1]
    source = request.data / STAGES / last.name
    out = request.out
    out.mkdir(parents=True, exist_ok=True)
    for name in _MODEL_FILES:
        if (source / name).is_file():
            shutil.copy2(source / name, out / name)
    evaluation = request.data / STAGES / EVALUATION
    shutil.copytree(evaluation, out / EVALUATION, dirs_exist_ok=True)
    write_fit_report(request, state, out)
    shutil.copy2(request.data / FIT_JSON, out / FIT_JSON)
