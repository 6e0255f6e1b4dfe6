"""A fit's plan: the renders, the training stages and the evaluation, sized to a budget.

The curriculum is the shipped model's recipe (docs/estimator.md, "The model shipped with
the bundled scene") made shorter where its measurements say so (docs/benchmarks.md):

- renders of random poses over the field, the robot at rest, from the start: the recipe's
  grids (3 cm, then 2 cm) only led up to its last stage on random poses, and the off-grid
  test is random poses ("80 000 random poses");
- one stage fine-tuning EfficientNet-Lite0's last block with the heads, what closed most of
  the gap to the paper ("the whole field with more training and fine-tuning"), on a cosine
  learning rate over a fixed number of epochs instead of the recipe's plateau steps and
  warm restarts, which need epochs a budget cannot be sure to have;
- a second block in front of it (a warm start, the recipe's stage 5) only once the renders
  reach `MAX_IMAGES`: it gained 0–4 % over more epochs of one block, for a second feature
  cache and 1.7× the epoch ("Fine-tuning a second block"), so data and epochs buy more
  until then;
- off-grid random poses (another seed) that no stage sees, for the metrics.

The budget decides how many images and epochs: `EPOCHS` epochs on as many images as the
time allows, within `MIN_IMAGES` … `MAX_IMAGES`; past those bounds the epochs shrink (down
to `MIN_EPOCHS`, then the images do) or grow (up to `MAX_EPOCHS`, then the second stage).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from estimator.fit.calibrate import Calibration
from scenes.cliargs import duration_text

# The first stage's epochs at the reference sizes, and their bounds; the rates: the recipe's
# 1e-3 for a fresh head, 2e-4 for its warm start with a second block (docs/estimator.md).
EPOCHS = 24
MIN_EPOCHS = 4
MAX_EPOCHS = 40
SECOND_MIN_EPOCHS = 2  # a second stage shorter than this is left out
RATES = (1e-3, 2e-4)
BLOCKS = (1, 2)
# Batches: 64 on the CPU (every figure in docs/benchmarks.md); 256 on a GPU, which 64
# leaves mostly idle, with the rate doubled (square-root scaling of Adam's rate with the
# batch).
CPU_BATCH = 64
GPU_BATCH = 256
# Images a fit renders for training: below MIN_IMAGES the whole-field error grows fast
# (5 cm grid 69 mm, 3 cm 35 mm: ../shared/docs/field-notes.md), so the epochs shrink first;
# MAX_IMAGES keeps two feature caches of 16 KB an image in memory on a laptop (3.2 GB).
MIN_IMAGES = 5_000
MAX_IMAGES = 100_000
FLOOR_IMAGES = 100  # what any budget gets, however small (a test, a look at the pipeline)
# The share of renders that show a decodable marker and so train (the field: 67 846 of
# 80 000 random poses, docs/estimator.md); the rest are rendered and set aside.
USABLE = 0.85
# Off-grid poses for the metrics: a twentieth of the training renders, 100 to 3000.
OFFGRID_SHARE = 1 / 20
OFFGRID_RANGE = (100, 3_000)
OFFGRID_SEED = 1_000_003  # added to --seed: never the training draws' seed
# What the estimates leave out: starting up, writing two model directories (each with an
# inference timing), the reports.
FIXED_S = 45.0
# A fit's epochs over its whole pool ran 1.13× the calibration's probe epoch (gathers from a
# pool of 400 MB instead of 4, a checkpoint written after each): measured with 24 600
# images, 76.9 s an epoch against 2.76 ms an image in the probe (docs/benchmarks.md, "fit").
EPOCH_MARGIN = 1.15
SPLIT = (0.9, 0.05, 0.05)  # more of the renders train; the off-grid set is the real test


@dataclass(frozen=True)
class Stage:
    """One step of a fit. kind: "collect" (render `images` random poses from `seed` into
    the data folder's `name`), "train" (fine-tune `blocks` blocks for `epochs` epochs from
    `lr` down a cosine, warm-started from the stage `init`) or "evaluate" (the last model on
    the off-grid renders). seconds: estimated wall time."""

    name: str
    kind: str
    seconds: float
    images: int = 0
    seed: int = 0
    blocks: int = 0
    epochs: int = 0
    lr: float = 0.0
    init: str | None = None

    def describe(self) -> str:
        if self.kind == "collect":
            return f"render {self.images:,} random poses (seed {self.seed}) into {self.name}/"
        if self.kind == "train":
            start = f"from {self.init}" if self.init else "from ImageNet"
            blocks = f"{self.blocks} block{'s' * (self.blocks > 1)}"
            return (f"train {self.name}: the last {blocks} and the heads, {self.epochs} "
                    f"epoch{'s' * (self.epochs != 1)}, lr {self.lr:g} cosine, {start}")  # fmt: skip
        return "evaluate on the off-grid renders"


@dataclass(frozen=True)
class FitPlan:
    """What a fit does and how long it should take (seconds, calibration included)."""

    budget_s: float
    stages: tuple[Stage, ...]
    batch_size: int
    calibration: Calibration
    seconds: float

    @property
    def too_small(self) -> bool:
        """Whether even the smallest plan overruns the budget."""
        return self.seconds > self.budget_s * 1.05

    def stage(self, name: str) -> Stage:
        return next(s for s in self.stages if s.name == name)

    def to_dict(self) -> dict:
        return {"budget_s": self.budget_s, "batch_size": self.batch_size,
                "seconds": self.seconds, "calibration": self.calibration.to_dict(),
                "stages": [dataclasses.asdict(s) for s in self.stages]}  # fmt: skip

    @classmethod
    def from_dict(cls, d: dict) -> FitPlan:
        return cls(d["budget_s"], tuple(Stage(**s) for s in d["stages"]), d["batch_size"],
                   Calibration.from_dict(d["calibration"]), d["seconds"])  # fmt: skip


def make_plan(budget_s: float, cal: Calibration, seed: int = 0) -> FitPlan:
    """The plan that fills `budget_s` seconds of wall time on the machine `cal` measured."""
    gpu = cal.device.startswith("cuda")
    batch = GPU_BATCH if gpu else CPU_BATCH
    scale = math.sqrt(batch / CPU_BATCH)
    f = cal.features_s
    e = {k: v * EPOCH_MARGIN for k, v in cal.epoch_s.items()}
    # Seconds per rendered training image apart from its epochs, per epoch of the first
    # stage, and per off-grid image (rendered, then its features for the last model).
    fixed_per = cal.render_s + USABLE * f[1]
    epoch_per = USABLE * e[1]
    offgrid_per = cal.render_s + USABLE * f[1]
    available = budget_s - cal.seconds - FIXED_S

    def offgrid(n: int) -> int:
        return int(min(max(round(n * OFFGRID_SHARE), OFFGRID_RANGE[0]), OFFGRID_RANGE[1]))

    def images_for(epochs: float) -> int:  # images that fill the budget at `epochs`
        per = fixed_per + epochs * epoch_per + OFFGRID_SHARE * offgrid_per
        return int(max(available, 0) / per)

    def epochs_for(n: int) -> float:  # epochs that fill the budget with `n` images
        return (available - n * fixed_per - offgrid(n) * offgrid_per) / (n * epoch_per)

    n, epochs, second = images_for(EPOCHS), float(EPOCHS), 0
    if n > MAX_IMAGES:
        n = MAX_IMAGES
        epochs = min(epochs_for(n), MAX_EPOCHS)
        left = (epochs_for(n) - epochs) * n * epoch_per - USABLE * n * f[2]
        second = int(left / (USABLE * n * e[2])) if left > 0 else 0
        second = second if second >= SECOND_MIN_EPOCHS else 0
    elif n < MIN_IMAGES:
        n = MIN_IMAGES
        epochs = epochs_for(n)
        if epochs < MIN_EPOCHS:  # too few epochs to learn: fewer images instead
            epochs = MIN_EPOCHS
            n = max(images_for(epochs), FLOOR_IMAGES)
    first = max(round(epochs), 2)
    m = offgrid(n)
    usable = USABLE * n
    last = 2 if second else 1
    stages = [
        Stage("renders", "collect", n * cal.render_s, images=n, seed=seed),
        Stage("offgrid", "collect", m * cal.render_s, images=m, seed=seed + OFFGRID_SEED),
        Stage("ft1", "train", usable * (f[1] + first * e[1]), blocks=1, epochs=first,
              lr=RATES[0] * scale),
    ]  # fmt: skip
    if second:
        stages.append(Stage("ft2", "train", usable * (f[2] + second * e[2]), blocks=2,
                            epochs=second, lr=RATES[1] * scale, init="ft1"))  # fmt: skip
    stages.append(Stage("evaluate", "evaluate", USABLE * m * f[last]))
    total = cal.seconds + FIXED_S + sum(s.seconds for s in stages)
    return FitPlan(budget_s, tuple(stages), batch, cal, total)


def plan_text(plan: FitPlan) -> str:
    """The plan as a few lines for the terminal: the machine, each stage and its time."""
    cal = plan.calibration
    lines = [
        f"fit plan for a budget of {duration_text(plan.budget_s)} on {cal.device}, "
        f"{cal.workers} render worker{'s' * (cal.workers != 1)} ({cal.renderer}, "
        f"{1 / cal.render_s:.0f} images/s), batch {plan.batch_size}:"
    ]
    for i, s in enumerate(plan.stages, 1):
        lines.append(f"  {i}. {s.describe()}: ~{duration_text(s.seconds)}")
    lines.append(f"  estimated {duration_text(plan.seconds)} in all, calibration "
                 f"({duration_text(cal.seconds)}) included")  # fmt: skip
    if plan.too_small:
        lines.append(f"  the budget is too small for this field: the smallest plan takes "
                     f"about {duration_text(plan.seconds)}")  # fmt: skip
    return "\n".join(lines)
