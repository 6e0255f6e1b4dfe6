"""`simtwo-bridge fit` against its budget: the off-grid error each budget reaches, the wall
time it took, and the shipped model on the same off-grid poses as the baseline.

Usage: python benchmarks/bench_fit.py [SCENE] --budgets 30m 60m 90m [--work DIR] [--device D]
                                      [--baseline MODEL_DIR | --no-baseline] [--seed S]

Each budget runs `simtwo-bridge fit SCENE --out WORK/fit-BUDGET --budget BUDGET` as a user
would, one after the other (two fits at once would share the CPUs and each overrun). A fit
that a session's end cut short continues when this script runs again with the same
arguments: its wall time then adds up its runs. The baseline (default: the bundled scene's
shipped model, for the bundled scene) is evaluated on each fit's own off-grid renders. The
paper's whole-field figures (Table 1: 10.0 / 7.0 mm, 6.05°) are the goal. Prints a Markdown
table, with the machine and the date.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import subprocess
import sys
from pathlib import Path

from estimator.fit.report import PAPER
from estimator.model.inference import BUNDLED_MODEL
from scenes.cliargs import duration, duration_text
from scenes.loader import BUNDLED_SCENE


def _fit(scene: Path, out: Path, budget: str, device: str, seed: int) -> dict:
    cmd = [sys.executable, "-m", "simtwo_bridge", "fit", str(scene), "--out", str(out),
           "--budget", budget, "--device", device, "--seed", str(seed), "--json"]  # fmt: skip
    print("$", " ".join(cmd[2:]), file=sys.stderr, flush=True)
    done = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)  # progress on stderr
    if done.returncode:
        sys.exit(f"fit {budget} failed ({done.returncode}); rerun to continue it")
    return json.loads(done.stdout)


def _baseline(model: Path, offgrid: Path, out: Path, device: str) -> dict:
    from estimator.evaluation.evaluate import evaluate

    evals, _ = evaluate(model, [offgrid], out, progress=False, device=device)
    m = evals[0].metrics
    return {"x.mae": m.x.mae, "y.mae": m.y.mae, "theta.mae": m.theta.mae, "n": m.n}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("scene", nargs="?", type=Path, default=BUNDLED_SCENE)
    p.add_argument("--budgets", nargs="+", default=["30m", "60m", "90m"])
    p.add_argument("--work", type=Path, default=Path("bench-fit"))
    p.add_argument("--device", default="auto")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--baseline", type=Path, default=None)
    p.add_argument("--no-baseline", action="store_true")
    args = p.parse_args()
    baseline = None if args.no_baseline else args.baseline
    if baseline is None and not args.no_baseline and args.scene.resolve() == BUNDLED_SCENE:
        baseline = BUNDLED_MODEL
    rows = []
    for budget in args.budgets:
        duration(budget)  # refuse a misspelt budget before hours of work
        out = args.work / f"fit-{budget}"
        result = _fit(args.scene, out, budget, args.device, args.seed)
        base = None
        if baseline is not None:
            base = _baseline(baseline, Path(result["data"]) / "offgrid",
                             args.work / f"baseline-{budget}", args.device)  # fmt: skip
        rows.append((budget, result, base))
        (args.work / "results.json").write_text(json.dumps(rows, indent=1))
    plan = json.loads((Path(rows[0][1]["data"]) / "fit.json").read_text())["plan"]
    cal = plan["calibration"]
    print(f"\n{args.scene.name}; {platform.processor() or platform.machine()}, "
          f"{cal['device']}, {cal['workers']} render workers ({cal['renderer']}); "
          f"{datetime.date.today().isoformat()}\n")  # fmt: skip
    print(
        "| budget | wall time | training images | epochs | off-grid MAE x / y [mm], θ [°] "
        "| vs the paper (x, y, θ) | baseline on the same poses | vs baseline (x, y, θ) |"
    )
    print("|---|--:|--:|--:|--:|--:|--:|--:|")
    for budget, result, base in rows:
        m = result["offgrid"]
        stages = {s["name"]: s for s in json.loads(
            (Path(result["data"]) / "fit.json").read_text())["plan"]["stages"]}  # fmt: skip
        mine = (m["x.mae"] * 1e3, m["y.mae"] * 1e3, m["theta.mae"])
        paper = "{:.2f}, {:.2f}, {:.2f}".format(*(a / b for a, b in zip(
            mine, (PAPER["x"], PAPER["y"], PAPER["theta"]), strict=True)))  # fmt: skip
        cells = ["—", "—"]
        if base is not None:
            theirs = (base["x.mae"] * 1e3, base["y.mae"] * 1e3, base["theta.mae"])
            cells = ["{:.1f} / {:.1f}, {:.2f}".format(*theirs),
                     "{:.2f}, {:.2f}, {:.2f}".format(*(a / b for a, b in zip(
                         mine, theirs, strict=True)))]  # fmt: skip
        print(f"| {budget} | {duration_text(result['elapsed_s'])} "
              f"| {stages['renders']['images']:,} "
              f"| {' + '.join(str(s['epochs']) for s in stages.values() if s['kind'] == 'train')} "
              f"| {mine[0]:.1f} / {mine[1]:.1f}, {mine[2]:.2f} | {paper} | {cells[0]} "
              f"| {cells[1]} |")  # fmt: skip


if __name__ == "__main__":
    main()
