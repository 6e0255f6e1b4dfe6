"""A fit's record in its data folder, ``fit.json``: what it was asked, its plan, the stages
done and the wall time spent, so that the same command continues where it stopped.

What decides the model (the scene's content, the budget, the seed, the region) is its
identity: a rerun that asks for another is refused, naming the option, rather than mixing
two fits' renders or stages. How it runs (--device, --workers, --quiet) may change between
runs: a fit started on a laptop may go on where there is a GPU.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from estimator.files import read_description, write_json
from estimator.fit.plan import FitPlan
from scenes.cliargs import UsageError, duration_text

FIT_JSON = "fit.json"
KIND = "simtwo-bridge fit"
FORMAT = 1


class FitError(ValueError):
    """A data folder that holds no fit, or another one than asked; a fit.json that cannot be
    read. Names the file."""


@dataclass(frozen=True)
class FitOptions:
    """The options that decide what a fit makes. scene_hash: the scene folder's content
    (`scenes.Scene.content_hash`); budget in seconds; region (x0, y0, x1, y1) m or None for
    the whole field."""

    scene: str
    scene_hash: str
    budget_s: float
    seed: int
    region: tuple[float, float, float, float] | None

    def to_dict(self) -> dict:
        region = list(self.region) if self.region else None
        return {"scene": self.scene, "scene_hash": self.scene_hash, "budget_s": self.budget_s,
                "seed": self.seed, "region": region}  # fmt: skip

    def differences(self, old: dict) -> list[str]:
        """What differs from an earlier run's options `old`, as the flags say it."""
        out = []
        if old.get("scene_hash") != self.scene_hash:
            then = str(old.get("scene_hash"))[:12]
            out.append(f"SCENE: {old.get('scene')} then (content {then}…), "
                       f"{self.scene} now (content {self.scene_hash[:12]}…)")  # fmt: skip
        if abs(float(old.get("budget_s", -1)) - self.budget_s) > 1e-6:
            out.append(f"--budget: {duration_text(float(old['budget_s']))} then, "
                       f"{duration_text(self.budget_s)} now")  # fmt: skip
        if old.get("seed") != self.seed:
            out.append(f"--seed: {old.get('seed')} then, {self.seed} now")
        theirs = tuple(old["region"]) if old.get("region") else None
        if theirs != self.region:
            out.append(f"--region: {_region(theirs)} then, {_region(self.region)} now")
        return out


def _region(region: tuple | None) -> str:
    return " ".join(f"{v:g}" for v in region) if region else "the whole field"


@dataclass
class FitState:
    """A fit's record (fit.json in its data folder), updated as its stages finish."""

    folder: Path
    options: FitOptions
    plan: FitPlan
    done: dict[str, dict[str, Any]] = field(default_factory=dict)
    elapsed_s: float = 0.0  # wall time of earlier runs, up to their last record
    runs: int = 0
    _since: float = field(default_factory=time.perf_counter, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def elapsed(self) -> float:
        """Wall seconds this fit has run, earlier runs included."""
        return self.elapsed_s + time.perf_counter() - self._since

    def finish(self, stage: str, **facts: Any) -> None:
        """Record `stage` as done, with what it did (`facts`), and save."""
        self.done[stage] = {**facts, "finished_at_s": round(self.elapsed, 1)}
        self.save()

    def save(self) -> None:
        """Write fit.json with the wall time so far."""
        with self._lock:
            now = time.perf_counter()
            self.elapsed_s += now - self._since
            self._since = now
            write_json(self.folder / FIT_JSON, {
                "kind": KIND, "format": FORMAT, "options": self.options.to_dict(),
                "plan": self.plan.to_dict(), "done": dict(self.done),
                "elapsed_s": round(self.elapsed_s, 3), "runs": self.runs,
            })  # fmt: skip

    @contextlib.contextmanager
    def saved_every(self, seconds: float = 60.0) -> Iterator[None]:
        """Save the record every `seconds` while the block runs, so that a killed run
        loses at most that much of the wall time it counts."""
        stop = threading.Event()

        def loop() -> None:
            while not stop.wait(seconds):
                with contextlib.suppress(OSError):  # a full disk: the next save may work
                    self.save()

        saver = threading.Thread(target=loop, name="fit-record", daemon=True)
        saver.start()
        try:
            yield
        finally:
            stop.set()
            saver.join()


def read_state(folder: Path) -> dict | None:
    """The fit.json in `folder` as written, None where there is none; FitError when it cannot
    be read."""
    path = folder / FIT_JSON
    if not path.exists():
        return None
    return read_description(path, KIND, FORMAT, FitError, "fit's data folder")


def resume_or_start(
    folder: Path, options: FitOptions, make_plan: Any, *, data_flag: str = "--data"
) -> tuple[FitState, bool]:
    """The fit in `folder` with `options`: the one recorded there (True), or a new one whose
    plan `make_plan()` makes (False). UsageError (exit 2, as `train` refuses another
    training's checkpoint) when the record there has other options, each difference named
    as the flags say it; FitError when `folder` holds other files than a fit's."""
    old = read_state(folder)
    if old is None:
        if folder.is_dir() and any(folder.iterdir()):
            raise FitError(f"{folder}: not empty and holds no {FIT_JSON}; choose another "
                           f"{data_flag} (or --out)")  # fmt: skip
        state = FitState(folder, options, make_plan())
        folder.mkdir(parents=True, exist_ok=True)
        state.runs = 1
        state.save()
        return state, False
    diffs = options.differences(old["options"])
    if diffs:
        raise UsageError(
            f"{folder / FIT_JSON}: this fit was started with other options, and continuing "
            f"it with these would mix two fits: " + "; ".join(diffs) + ". Run it with the "
            f"options it started with, or pick another --out (or {data_flag}) for a new fit"
        )
    try:
        plan = FitPlan.from_dict(old["plan"])
    except (KeyError, TypeError, ValueError) as e:
        raise FitError(f"{folder / FIT_JSON}: its plan cannot be read ({e!r})") from e
    state = FitState(folder, options, plan, dict(old.get("done", {})),
                     float(old.get("elapsed_s", 0.0)), int(old.get("runs", 0)) + 1)  # fmt: skip
    state.save()
    return state, True
