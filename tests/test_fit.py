"""`simtwo-bridge fit`: the plan sized to a budget, the record that continues a fit, and the
whole command on a corner of the bundled field, killed mid-stage and run again."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from estimator.fit.calibrate import Calibration
from estimator.fit.plan import MAX_IMAGES, MIN_IMAGES, FitPlan, make_plan, plan_text
from estimator.fit.state import FIT_JSON, FitError, FitOptions, resume_or_start
from scenes.cliargs import UsageError

# A machine like this one, roughly (seconds per image): what the plan's arithmetic needs.
CAL = Calibration("cpu", 2, "tiny", {"tiny": 1 / 150, "egl": None}, 1 / 150,
                  {1: 0.015, 2: 0.014}, {1: 0.0025, 2: 0.0055}, 64, 40.0)  # fmt: skip


def _total_epochs(plan: FitPlan) -> int:
    return sum(s.epochs for s in plan.stages if s.kind == "train")


def test_plan_fills_the_budget_and_grows_with_it():
    plans = [make_plan(b, CAL) for b in (1800, 3600, 5400)]
    for plan in plans:
        assert abs(plan.seconds - plan.budget_s) < 0.02 * plan.budget_s  # it fills the budget
        assert not plan.too_small
        names = [s.name for s in plan.stages]
        assert names == ["renders", "offgrid", "ft1", "evaluate"]  # one stage until the cap
        assert plan.stage("renders").seed != plan.stage("offgrid").seed  # off-grid: unseen poses
    images = [p.stage("renders").images for p in plans]
    assert images[0] < images[1] < images[2]
    assert all(MIN_IMAGES <= n <= MAX_IMAGES for n in images)
    assert "ft1" in plan_text(plans[0]) and "1 h 30 min" in plan_text(plans[2])


def test_plan_beyond_the_image_cap_trains_longer_then_a_second_block():
    longer, longest = make_plan(4 * 3600, CAL), make_plan(12 * 3600, CAL)
    for plan in (longer, longest):
        assert plan.stage("renders").images == MAX_IMAGES
        assert abs(plan.seconds - plan.budget_s) < 0.05 * plan.budget_s
    assert _total_epochs(longer) > _total_epochs(make_plan(3600, CAL))
    second = longest.stage("ft2")  # a warm start from the first stage, one more block
    assert second.init == "ft1" and second.blocks == 2 and second.lr < longest.stage("ft1").lr
    assert [s.name for s in longest.stages][-1] == "evaluate"


def test_a_tiny_budget_gets_the_smallest_plan_and_says_so():
    tiny = make_plan(60, CAL)  # about the calibration's own time
    assert tiny.too_small and "too small" in plan_text(tiny)
    assert tiny.stage("renders").images >= 100 and tiny.stage("ft1").epochs >= 2


def test_plan_on_a_gpu_uses_larger_batches_at_a_higher_rate():
    gpu = Calibration(**{**CAL.__dict__, "device": "cuda:0"})
    cpu_plan, gpu_plan = make_plan(3600, CAL), make_plan(3600, gpu)
    assert gpu_plan.batch_size > cpu_plan.batch_size
    assert gpu_plan.stage("ft1").lr > cpu_plan.stage("ft1").lr


def test_plan_survives_its_record():
    plan = make_plan(3600, CAL, seed=4)
    assert FitPlan.from_dict(json.loads(json.dumps(plan.to_dict()))) == plan


def _options(**changes) -> FitOptions:
    base = {"scene": "/scenes/field", "scene_hash": "abc123", "budget_s": 3600.0, "seed": 0,
            "region": None}  # fmt: skip
    return FitOptions(**{**base, **changes})


def test_a_changed_option_is_refused_naming_it(tmp_path: Path):
    plans = []

    def plan() -> FitPlan:
        plans.append(make_plan(3600, CAL))
        return plans[-1]

    state, resumed = resume_or_start(tmp_path / "data", _options(), plan)
    assert not resumed and (tmp_path / "data" / FIT_JSON).is_file()
    state.finish("renders", images=10)
    again, resumed = resume_or_start(tmp_path / "data", _options(), plan)
    assert resumed and len(plans) == 1  # the recorded plan, not a new calibration
    assert again.done["renders"]["images"] == 10 and again.runs == 2
    for change, flag in (({"budget_s": 7200.0}, "--budget"), ({"seed": 3}, "--seed"),
                         ({"region": (0, 0, 1, 1)}, "--region"),
                         ({"scene_hash": "def456"}, "SCENE")):  # fmt: skip
        with pytest.raises(UsageError, match=flag):
            resume_or_start(tmp_path / "data", _options(**change), plan)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(FitError, match="not empty"):
        resume_or_start(tmp_path / "other", _options(), plan)


# The whole command on a corner of the bundled field, with a budget that gets the smallest
# plan: two renders of about a hundred images, two short training stages, the evaluation.
REGION = ["-0.2", "-0.2", "0.2", "0.2"]


def _fit(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "simtwo_bridge", "fit", "--out", str(out), "--region", *REGION,
            "--budget", "1m", "--renderer", "tiny", "--workers", "1", "--device", "cpu",
            "--quiet", "--json", *extra]  # fmt: skip


def _train_log_epochs(path: Path) -> list[int]:
    from estimator.training.curves import read_train_log

    return [r["epoch"] for r in read_train_log(path)]


def test_fit_killed_mid_stage_continues_and_makes_an_ordinary_model(tmp_path: Path):
    out, data = tmp_path / "model", tmp_path / "model-data"
    stages = data / "stages"
    log = tmp_path / "first-run.log"
    with log.open("wb") as sink:
        proc = subprocess.Popen(_fit(out), stdout=subprocess.DEVNULL, stderr=sink)
    killed_in = None
    deadline = time.monotonic() + 300
    while proc.poll() is None and time.monotonic() < deadline:
        found = [p for p in stages.glob("*/checkpoint.pt")] if stages.is_dir() else []
        if found:
            proc.kill()  # SIGKILL where there is one: nothing is cleaned up
            killed_in = found[0].parent.name
            break
        time.sleep(0.02)
    proc.wait(timeout=60)
    assert killed_in is not None, log.read_text()
    record = json.loads((data / FIT_JSON).read_text())
    assert "renders" in record["done"] and killed_in not in record["done"]

    done = subprocess.run(_fit(out), capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    by_name = {s["name"]: s for s in result["stages"]}
    assert result["resumed"]
    assert by_name["renders"]["kept"] and by_name["offgrid"]["kept"]  # no render made again
    plan = {s["name"]: s for s in record["plan"]["stages"]}
    killed = by_name[killed_in]
    assert not killed["kept"] and killed["resumed_at"] >= 1  # its checkpoint's epochs kept
    trained = [s["name"] for s in record["plan"]["stages"] if s["kind"] == "train"]
    for name in trained:  # every planned epoch ran once, none twice
        epochs = _train_log_epochs(stages / name / "train_log.csv")
        assert epochs == list(range(1, plan[name]["epochs"] + 1))
        assert not (stages / name / "checkpoint.pt").exists()
    assert result["offgrid"]["n"] > 50 and result["offgrid"]["x.mae"] < 0.5

    # An ordinary model directory: the estimator loads it and answers an off-grid image.
    from estimator.data.dataset import open_dataset
    from estimator.data.images import load_image
    from estimator.model.inference import PoseEstimator

    estimator = PoseEstimator.load(out, runtime="torch", device="cpu")
    row = open_dataset(data / "offgrid").training_rows()[0]
    estimate = estimator.predict(load_image(data / "offgrid" / row.file))
    assert abs(estimate.x - row.x) < 0.5 and abs(estimate.y - row.y) < 0.5
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "Off the grid" in report and (out / "training.png").is_file()
    total = sum(plan[name]["epochs"] for name in trained)
    assert _train_log_epochs(out / "train_log.csv") == list(range(1, total + 1))

    changed = subprocess.run(_fit(out, "--seed", "5"), capture_output=True, text=True,
                             timeout=120)  # fmt: skip
    assert changed.returncode == 2 and "--seed: 0 then, 5 now" in changed.stderr


def test_the_record_counts_the_wall_time_while_a_stage_runs(tmp_path: Path):
    state, _ = resume_or_start(tmp_path / "data", _options(), lambda: make_plan(3600, CAL))
    with state.saved_every(0.05):
        time.sleep(0.5)  # a stage's work; a kill now would keep what the record says
        on_disk = json.loads((tmp_path / "data" / FIT_JSON).read_text())["elapsed_s"]
    assert on_disk > 0.2
