"""``shaketable tune``: tune one controller's free gains on the scenario's training split."""

from __future__ import annotations

import datetime as dt
import shlex
import shutil
import sys
import time
from pathlib import Path

import typer

from shaketable.errors import ConfigError
from shaketable.output.folders import ResultFolder
from shaketable.studies.tuning import DEFAULT_BUDGET, DEFAULT_POPULATION

TUNABLE = ("pid", "smc", "fsmc", "tvc")
_STRUCTURE_CHOICES = {"bare": (False,), "structure": (True,), "both": (False, True)}
# What a tuning's folder holds (replaced whole by the next tuning given it).
TUNE_FILES = frozenset({"tune.json", "tuned_*.toml", "evaluation.json"})


def _subset(name: str, count: int | None, items: tuple, what: str, spread: bool) -> tuple:
    """``count`` of the split's ``items`` (all when None): the first ones, or, ``spread``,
    evenly spaced over the list (records: the first, then one every len / count, so a few
    records still span the suite's events)."""
    if count is None:
        return items
    if not 1 <= count <= len(items):
        raise ConfigError(f"{name} {count}: expected 1-{len(items)} (the training split's "
                          f"{what}); give a smaller number or omit it")
    if not spread:
        return items[:count]
    return tuple(items[i * len(items) // count] for i in range(count))


def tune(
    controller: str = typer.Option(..., "--controller", help="pid, smc, fsmc or tvc."),
    estimator: str = typer.Option("none", "--estimator",
                                  help="Feedback: none (raw sensors) or a filter, e.g. aukf."),
    twin: str = typer.Option("realistic", "--twin", help="realistic or ideal."),
    observer: str | None = typer.Option(
        None, "--observer", help="Also tune this observer's declared parameters "
        "(controllers/free_parameters.py, OBSERVER_PARAMETERS)."),
    budget: int = typer.Option(DEFAULT_BUDGET, "--budget",
                               help="Objective evaluations, the same for every controller."),
    population: int = typer.Option(DEFAULT_POPULATION, "--population",
                                   help="Differential evolution's population (any controller)."),
    seed: int = typer.Option(0, "--seed", help="The optimiser's seed."),
    records: int | None = typer.Option(
        None, "--records", help="Use N training components spread over the split (default: "
        "all)."),
    plant_draws: int | None = typer.Option(
        None, "--plant-draws", help="Use the first N of the split's plant seeds (default: all)."),
    structure: str | None = typer.Option(
        None, "--structure", help="bare, structure or both (default: the split's cases)."),
    duration: float | None = typer.Option(
        None, "--duration", help="Seconds of each record (default: the split's duration_s)."),
    scenario: Path | None = typer.Option(None, "--scenario",
                                         help="Scenario TOML with [tuning] (default: packaged)."),
    config: Path | None = typer.Option(None, "--config",
                                       help="Twin TOML whose gains are the start."),
    workers: int | None = typer.Option(None, "--workers",
                                       help="Processes running the runs (default: all cores)."),
    out: Path | None = typer.Option(None, "--out", help="Folder (default runs/tune-CONTROLLER)."),
    record_in_scenario: bool = typer.Option(
        False, "--record-in-scenario",
        help="Also write [tuning.result.CONTROLLER] into the scenario file."),
    evaluate: Path | None = typer.Option(
        None, "--evaluate", help="No search: measure the start and this tuned fragment on the "
        "cases (OUT/evaluation.json)."),
) -> None:
    """Tune a controller's free gains on the training split (docs/control.md, "Tuning")."""
    from shaketable.controllers.free_parameters import free_parameters
    from shaketable.sim.config import load_config
    from shaketable.studies.records import default_jobs
    from shaketable.studies.scenarios import load_scenario
    from shaketable.studies.tuning import optimise
    from shaketable.studies.tuning_objective import (
        RunContext,
        RunPool,
        prepare_references,
        tuning_cases,
    )
    from shaketable.studies.tuning_output import fragment_name, summary, write_result
    from shaketable.studies.tuning_output import record_in_scenario as record_scenario

    argv = ["shaketable", "tune", *sys.argv[2:]] if sys.argv[1:2] == ["tune"] else None
    _check_options(controller, estimator, twin, budget, population, workers, duration,
                   structure, scenario, config, evaluate)
    scen = load_scenario(scenario)
    split = scen.tuning
    if split is None:
        raise ConfigError(f"scenario {str(scenario or 'data/scenario.toml')!r} has no [tuning] "
                          "table; add one (see the packaged data/scenario.toml)")
    forbidden = {r.fallback for r in scen.records if r.fallback} | {r.key for r in scen.records}
    names = _subset("--records", records, split.train_records(forbidden), "components", True)
    seeds = _subset("--plant-draws", plant_draws, split.plant_seeds, "plant seeds", False)
    structures = split.structures if structure is None else _STRUCTURE_CHOICES[structure]
    duration_s = split.duration_s if duration is None else duration
    cfg = load_config(config)
    parameters = free_parameters(controller, observer)
    missing = [p.key for p in parameters
               if not hasattr(getattr(cfg, p.section, None), p.name)]
    if missing:
        raise ConfigError(f"free parameter {missing[0]} is not a setting of this "
                          "configuration; declare it on an existing section")
    start = {p.key: float(getattr(getattr(cfg, p.section), p.name)) for p in parameters}
    cases = tuning_cases(names, structures, seeds)
    out_dir = out or Path("runs") / f"tune-{controller}"
    # checked by content before the work, locked; each batch's result moved in whole
    with ResultFolder(out_dir, "--out", known=TUNE_FILES) as folder:
        out_dir = folder.path

        meta = {
            "controller": controller, "estimator": estimator, "twin": twin,
            "observer": observer,
            "split": {**split.as_dict(),
                      "scenario": str(scenario or "packaged data/scenario.toml")},
            "cases": {"records": list(names), "plant_seeds": list(seeds),
                      "structures": ["structure" if s else "bare" for s in structures],
                      "duration_s": duration_s, "runs_per_evaluation": len(cases)},
            "command": (shlex.join(argv) if argv
                        else f"shaketable tune --controller {controller}"),
            "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        }
        say = sys.stderr.write
        say(f"tune {controller}: {len(parameters)} gains, budget {budget} evaluations x "
            f"{len(cases)} runs ({len(names)} records x {len(structures)} structure cases x "
            f"{len(seeds)} plants, {duration_s:g} s each); preparing the references\n")
        context = RunContext(cfg, prepare_references(cfg, cases, duration_s), controller,
                             estimator, twin, split.seed, cfg.evaluation.band_hz)
        started = time.perf_counter()
        fragment = out_dir / fragment_name(controller)

        def on_batch(outcome) -> None:
            best = outcome.best
            say(f"tune {controller}: {len(outcome.evaluations)}/{budget} evaluations, best "
                f"{best.score.cost:.3f} (start {outcome.start.score.cost:.3f}), "
                f"{_clock(started)} elapsed\n")
            record = summary(outcome, meta)
            folder.write(lambda d: write_result(d, record, outcome))

        def on_run(done: int, total: int) -> None:
            if done == total or done % max(1, len(cases)) == 0:
                say(f"tune {controller}:   {done}/{total} runs of this generation\n")

        n_workers = workers or default_jobs()
        if evaluate is not None:
            _evaluate(evaluate, parameters, start, RunPool(context, cases, workers=n_workers,
                                                          progress=on_run), folder, meta)
            return
        with RunPool(context, cases, workers=n_workers, progress=on_run) as pool:
            # an interrupt ends the search, which returns what it has, partial
            outcome = optimise(parameters, start, pool, budget=budget, population=population,
                               seed=seed, on_batch=on_batch)
        record = summary(outcome, meta)
        folder.write(lambda d: write_result(d, record, outcome))
        if outcome.best is None:
            raise KeyboardInterrupt(f"interrupted before any evaluation finished; {out_dir}/"
                                    "tune.json says so")
        if record_in_scenario and not outcome.partial:
            from importlib import resources

            packaged = resources.files("shaketable") / "data" / "scenario.toml"
            with resources.as_file(packaged) as p:
                record_scenario(scenario or p, record)
        sys.stdout.write(f"{controller}: objective {record['objective_start']:.3f} -> "
                         f"{record['objective_tuned']:.3f} after {record['evaluations']} "
                         f"evaluations; gains: {fragment}\n")
        if outcome.partial:
            not_recorded = " (not recorded in the scenario)" if record_in_scenario else ""
            sys.stderr.write(f"interrupted: the best gains so far are in {fragment}, marked "
                             f"partial{not_recorded}\n")
            raise typer.Exit(130)


def _check_options(controller: str, estimator: str, twin: str, budget: int, population: int,
                   workers: int | None, duration: float | None, structure: str | None,
                   scenario: Path | None, config: Path | None, evaluate: Path | None
                   ) -> None:
    """One-line errors for the options that need nothing loaded."""
    from shaketable.sim.runner import ESTIMATORS, TWINS
    from shaketable.studies.tuning import check_search

    if controller not in TUNABLE:
        raise ConfigError(f"--controller {controller!r} is unknown; expected one of "
                          f"{', '.join(TUNABLE)}")
    if estimator not in ESTIMATORS:
        raise ConfigError(f"--estimator {estimator!r} is unknown; expected one of "
                          f"{', '.join(ESTIMATORS)}")
    if twin not in TWINS:
        raise ConfigError(f"--twin {twin!r} is unknown; expected one of {', '.join(TWINS)}")
    check_search(budget, population)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: expected at least 1 process")
    if duration is not None and not duration > 0:
        raise ConfigError(f"--duration {duration}: expected a positive number of seconds")
    if structure is not None and structure not in _STRUCTURE_CHOICES:
        raise ConfigError(f"--structure {structure!r} is unknown; expected bare, structure "
                          "or both")
    for name, path in (("--scenario", scenario), ("--config", config),
                       ("--evaluate", evaluate)):
        if path is not None and not path.is_file():
            raise ConfigError(f"{name} {str(path)!r} not found; give the path of a TOML file")


def _evaluate(fragment: Path, parameters, start: dict[str, float], pool,
              folder: ResultFolder, meta: dict) -> None:
    """The objective of the start and of ``fragment``'s gains on the same cases."""
    import json

    from shaketable.output.files import json_safe
    from shaketable.output.folders import MARKER
    from shaketable.params import read_toml

    data = read_toml(fragment)
    try:
        tuned = {p.key: float(data[p.section][p.name]) for p in parameters}
    except (KeyError, TypeError, ValueError):
        raise ConfigError(f"--evaluate {str(fragment)!r}: expected the sections and gains "
                          f"{', '.join(p.key for p in parameters)}, as tune writes them") from None
    with pool:
        scores = pool([start, tuned])
    rows = {name: {"candidate": c, "objective": s.cost, "stops": s.stops, "runs": list(s.runs)}
            for name, c, s in zip(("start", "tuned"), (start, tuned), scores, strict=True)}
    text = json.dumps(json_safe({**meta, "fragment": str(fragment), **rows}), indent=1) + "\n"

    def write(tmp: Path) -> None:
        # beside the tuning it measures (the folder is replaced whole: its files are kept)
        if folder.path.is_dir():
            for p in folder.path.iterdir():
                if p.is_file() and p.name != MARKER:
                    shutil.copy2(p, tmp / p.name)
        (tmp / "evaluation.json").write_text(text)

    folder.write(write)
    sys.stdout.write(f"{meta['controller']}: objective start {scores[0].cost:.3f} "
                     f"({scores[0].stops} stops), tuned {scores[1].cost:.3f} "
                     f"({scores[1].stops} stops) over {meta['cases']['runs_per_evaluation']} "
                     "runs\n")


def _clock(start: float) -> str:
    s = int(time.perf_counter() - start)
    return f"{s // 60}:{s % 60:02d}"
