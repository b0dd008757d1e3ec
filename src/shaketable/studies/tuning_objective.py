"""The tuning objective and the runs that measure it, in parallel over the cores.

A candidate's cost is the mean over the tuning runs (training records x plant draws x
structure cases) of

    cost_run = nrmse_acceleration_band_pct + DISPLACEMENT_WEIGHT x nrmse_displacement_pct

(both in % of their reference's peak, the acceleration band-passed to the lab's band), and of
STOP_PENALTY for a run that ends in a safety stop or with a non-finite figure: the table lost is
a failure, far worse than any run that finishes. A candidate is a mapping ``"section.field" ->
value`` applied over the configuration the runs start from.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the configuration (and with it Numba) is a run's import, not `--help`'s
    from shaketable.sim.config import TwinConfig

# Equal weight per percent: a displacement NRMSE of 1 % costs as much as 1 % of band
# acceleration NRMSE. The term keeps a controller from buying acceleration with drift.
DISPLACEMENT_WEIGHT = 1.0
# In % like the run costs; above any finishing run's (a raw NRMSE of 100 % is a table that
# does not move), so one stop outweighs every finishing run of an evaluation.
STOP_PENALTY = 1000.0
RUN_METRICS = ("nrmse_acceleration_band_pct", "nrmse_displacement_pct",
               "rmse_displacement_mm", "nrmse_acceleration_pct")


@dataclass(frozen=True)
class TuningCase:
    """One run of every evaluation: a record, a structure case, a drawn plant."""

    record: str
    structure: bool
    plant_seed: int


@dataclass(frozen=True)
class Score:
    """A candidate's cost and the runs it is the mean of."""

    cost: float
    runs: tuple[dict[str, Any], ...] = ()

    @property
    def stops(self) -> int:
        return sum(1 for r in self.runs if r.get("safety_stop"))


def run_cost(metrics: dict[str, Any]) -> float:
    """One run's cost (module docstring): a stop or a non-finite figure is STOP_PENALTY."""
    if metrics.get("safety_stop"):
        return STOP_PENALTY
    value = (float(metrics["nrmse_acceleration_band_pct"])
             + DISPLACEMENT_WEIGHT * float(metrics["nrmse_displacement_pct"]))
    return value if math.isfinite(value) else STOP_PENALTY


def apply_candidate(cfg: TwinConfig, candidate: dict[str, float]) -> TwinConfig:
    """``cfg`` with each ``"section.field"`` of ``candidate`` set."""
    by_section: dict[str, dict[str, float]] = {}
    for key, value in candidate.items():
        section, _, name = key.partition(".")
        by_section.setdefault(section, {})[name] = float(value)
    return dataclasses.replace(cfg, **{
        s: dataclasses.replace(getattr(cfg, s), **fields) for s, fields in by_section.items()})


@dataclass(frozen=True)
class RunContext:
    """What every tuning run shares: the configuration, the references, the run's options."""

    cfg: TwinConfig
    references: dict[tuple[str, bool], Any]  # (record, structure) -> 1 kHz reference
    controller: str
    estimator: str
    twin: str
    seed: int
    band_hz: tuple[float, float]


def measure(context: RunContext, candidate: dict[str, float], case: TuningCase
            ) -> dict[str, Any]:
    """Run ``case`` with ``candidate``'s gains; the run's figures of the objective."""
    from shaketable.output.summary import tracking_metrics
    from shaketable.sim.runner import simulate

    result = simulate(context.references[(case.record, case.structure)],
                      apply_candidate(context.cfg, candidate), controller=context.controller,
                      estimator=context.estimator, structure=case.structure, seed=context.seed,
                      twin=context.twin, plant_seed=case.plant_seed)
    if result.meta["interrupted"]:
        raise KeyboardInterrupt
    metrics = tracking_metrics(result, context.band_hz)
    out = {"record": case.record, "structure": case.structure, "plant_seed": case.plant_seed,
           "safety_stop": result.meta["safety_stop"] or "",
           **{k: float(metrics[k]) for k in RUN_METRICS}}
    out["cost"] = run_cost(out)
    return out


_worker_context: RunContext | None = None


def _init_worker(context: RunContext) -> None:
    global _worker_context
    # The parent owns interrupts: it terminates the pool and keeps what has finished.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _worker_context = context


def _measure_in_worker(task: tuple[dict[str, float], TuningCase]) -> dict[str, Any]:
    assert _worker_context is not None
    return measure(_worker_context, *task)


RunProgress = Callable[[int, int], None]  # (runs finished, runs in the batch)


@dataclass
class RunPool:
    """Measures batches of candidates over the cases, on ``workers`` processes (1: in this one).

    Use as a context manager; an interrupt terminates the workers at once.
    """

    context: RunContext
    cases: tuple[TuningCase, ...]
    workers: int = 1
    progress: RunProgress | None = None
    _pool: Any = field(default=None, init=False, repr=False)

    def __enter__(self) -> RunPool:
        if self.workers > 1:
            # spawn: a fresh interpreter per worker, never a fork of a parent holding threads
            ctx = multiprocessing.get_context("spawn")
            self._pool = ctx.Pool(self.workers, initializer=_init_worker,
                                  initargs=(self.context,))
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        if self._pool is not None and exc_type is None:
            self._pool.close()
            self._pool.join()
            self._pool = None
        self._stop()

    def __call__(self, candidates: Sequence[dict[str, float]]) -> list[Score]:
        try:
            rows = self._rows([(c, case) for c in candidates for case in self.cases])
        except KeyboardInterrupt:
            # the runs queued behind the interrupted ones are not wanted any more
            self._stop()
            raise
        n = len(self.cases)
        out = []
        for i in range(len(candidates)):
            runs = tuple(rows[i * n:(i + 1) * n])
            out.append(Score(sum(r["cost"] for r in runs) / n, runs))
        return out

    def _rows(self, tasks: list[tuple[dict[str, float], TuningCase]]) -> list[dict[str, Any]]:
        rows: list[dict[str, Any]] = []
        if self._pool is None:
            for task in tasks:
                rows.append(measure(self.context, *task))
                self._tick(len(rows), len(tasks))
        else:
            pending = [self._pool.apply_async(_measure_in_worker, (t,)) for t in tasks]
            for job in pending:
                while not job.ready():  # a timed wait lets an interrupt through at once
                    job.wait(0.5)
                rows.append(job.get())
                self._tick(len(rows), len(tasks))
        return rows

    def _stop(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def _tick(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)


def tuning_cases(records: Sequence[str], structures: Sequence[bool],
                 plant_seeds: Sequence[int]) -> tuple[TuningCase, ...]:
    """Every record x structure case x plant draw, records outermost."""
    return tuple(TuningCase(r, s, p) for r in records for s in structures for p in plant_seeds)


def prepare_references(cfg: TwinConfig, cases: Sequence[TuningCase], duration_s: float
                       ) -> dict[tuple[str, bool], Any]:
    """Each (record, structure) reference once, scaled as `run` scales it (the largest factor
    that fits the table with that structure)."""
    from shaketable.sim.reference import prepare_reference

    out: dict[tuple[str, bool], Any] = {}
    for case in cases:
        key = (case.record, case.structure)
        if key not in out:
            out[key] = prepare_reference(case.record, cfg, structure=case.structure,
                                         duration_s=duration_s).reference
    return out
