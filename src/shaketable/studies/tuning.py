"""Tune a controller's free gains with SciPy's differential evolution, on a fixed budget.

Every controller gets the same search: the same number of objective evaluations (``budget``),
the same population size whatever its number of gains, the same seed. The first member of the
initial population is the configuration's own gains (so the "before" figure is measured with the
rest, and the result is never worse than the start on the cases it was tuned on); the others are a
Latin hypercube over the bounds (controllers/free_parameters.py) in the optimiser's coordinates
(log10 where a gain spans decades). Differential evolution (``best1bin``, dithered mutation
0.5-1, crossover 0.7, SciPy's defaults) then runs until the budget is spent; it evaluates a
generation at a time, so a generation's candidates run in parallel.

The objective is injected (``evaluate``: a batch of candidates to their :class:`Score`), so the
same code path is tested on a cheap function whose optimum is known.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from shaketable.errors import ConfigError
from shaketable.studies.tuning_objective import Score

if TYPE_CHECKING:  # `shaketable --help` imports this module for its defaults: neither NumPy
    import numpy as np  # nor the controllers' package (it sets up Numba's cache)

    from shaketable.controllers.free_parameters import FreeParameter

DEFAULT_BUDGET = 40  # evaluations per controller: a 10-member initial population + 3 generations
DEFAULT_POPULATION = 10
MIN_POPULATION = 5  # differential evolution's best1bin draws 2 distinct partners besides the best

Evaluate = Callable[[Sequence[dict[str, float]]], list[Score]]


@dataclass(frozen=True)
class Evaluation:
    index: int  # 0: the start (the configuration's own gains)
    candidate: dict[str, float]
    score: Score


@dataclass
class TuningOutcome:
    """Every evaluation so far; ``partial`` when it stopped before the budget was spent."""

    parameters: tuple[FreeParameter, ...]
    budget: int
    population: int
    seed: int
    evaluations: list[Evaluation] = field(default_factory=list)
    partial: bool = True

    @property
    def start(self) -> Evaluation | None:
        return self.evaluations[0] if self.evaluations else None

    @property
    def best(self) -> Evaluation | None:
        if not self.evaluations:
            return None
        return min(self.evaluations, key=lambda e: (e.score.cost, e.index))


class _BudgetSpentError(Exception):
    pass


def check_search(budget: int, population: int) -> None:
    """One-line errors for the search's size."""
    if population < MIN_POPULATION:
        raise ConfigError(f"--population {population}: expected at least {MIN_POPULATION} "
                          "(differential evolution needs partners to mix); give e.g. 10")
    if budget < population:
        raise ConfigError(f"--budget {budget}: expected at least the population ({population}) "
                          "so the initial population is evaluated in full; give a larger budget "
                          "or a smaller --population")


def optimise(parameters: Sequence[FreeParameter], start: dict[str, float], evaluate: Evaluate,
             *, budget: int = DEFAULT_BUDGET, population: int = DEFAULT_POPULATION,
             seed: int = 0, on_batch: Callable[[TuningOutcome], Any] | None = None
             ) -> TuningOutcome:
    """Search ``parameters`` from ``start`` (``"section.field" -> value``) for the least cost.

    ``on_batch`` is called after each evaluated batch (to keep the best so far on disk). An
    interrupt (KeyboardInterrupt) ends the search: the outcome holds what was evaluated, partial.
    """
    import numpy as np
    from scipy.optimize import differential_evolution
    from scipy.stats import qmc

    check_search(budget, population)
    params = tuple(parameters)
    outside = [p.key for p in params if not p.contains(float(start[p.key]))]
    if outside:
        p = next(q for q in params if q.key == outside[0])
        raise ConfigError(f"{p.key} = {start[p.key]:g} lies outside the tuning bounds "
                          f"[{p.low:g}, {p.high:g}]; start from a configuration inside them")
    lows = np.array([p.unit_bounds[0] for p in params])
    highs = np.array([p.unit_bounds[1] for p in params])
    outcome = TuningOutcome(params, budget, population, seed)

    start_u = [p.to_unit(float(start[p.key])) for p in params]

    def gains(u: np.ndarray) -> dict[str, float]:
        # a coordinate carried over from the start is the start's value exactly, not its
        # round trip through SciPy's unit scaling and log10 (an ulp or two away)
        return {p.key: float(start[p.key]) if abs(v - s0) <= 1e-12 * (hi - lo)
                else p.from_unit(float(v))
                for p, v, s0, lo, hi in zip(params, u, start_u, lows, highs, strict=True)}

    def batch(_func: object, xs: Any) -> list[float]:
        xs = [np.asarray(x, dtype=float) for x in xs]
        room = budget - len(outcome.evaluations)
        take = xs[:room]
        candidates = [gains(x) for x in take]
        scores = evaluate(candidates)
        for c, s in zip(candidates, scores, strict=True):
            outcome.evaluations.append(Evaluation(len(outcome.evaluations), c, s))
        if on_batch is not None:
            on_batch(outcome)
        if len(outcome.evaluations) >= budget:
            raise _BudgetSpentError
        return [s.cost for s in scores]

    init = qmc.LatinHypercube(d=len(params), rng=np.random.default_rng(seed)).random(population)
    init = lows + init * (highs - lows)
    init[0] = start_u
    try:
        differential_evolution(
            _never_called, list(zip(lows, highs, strict=True)), init=init, workers=batch,
            updating="deferred", polish=False, maxiter=10**6, tol=0.0, atol=0.0,
            rng=np.random.default_rng(seed))
        outcome.partial = False  # converged (every member alike) before the budget
    except _BudgetSpentError:
        outcome.partial = False
    except KeyboardInterrupt:
        outcome.partial = True
    return outcome


def _never_called(x: np.ndarray) -> float:
    # every evaluation goes through the batch map above
    raise AssertionError("differential evolution evaluated outside its workers map")
