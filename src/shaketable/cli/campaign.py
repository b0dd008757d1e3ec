"""``shaketable campaign``: many runs on Dask, each stored in Parquet as it finishes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from shaketable import choices
from shaketable.errors import ConfigError


def campaign(
    definition: Path | None = typer.Argument(
        None, help="Campaign TOML ([campaign] and [twin] tables); options override it."),
    records: Path | None = typer.Option(None, "--records", help="Folder of record files."),
    suite: str | None = typer.Option(None, "--suite", help="Built-in suite: fema-farfield."),
    configs: str | None = typer.Option(
        None, "--configs", help="controller+estimator list, e.g. pid+none,fsmc+aukf."),
    factorial: bool = typer.Option(False, "--factorial",
                                   help="Every controller x every estimator."),
    seeds: int | None = typer.Option(None, "--seeds", help="Sensor-noise seeds per case (3)."),
    plant_draws: int | None = typer.Option(
        None, "--plant-draws", help="Plants drawn from the twin's uncertainty (plant_seed)."),
    duration: float | None = typer.Option(None, "--duration",
                                          help="Seconds of each record (default: all)."),
    structure: str | None = typer.Option(None, "--structure", help="bare, structure or both."),
    config: Path | None = typer.Option(None, "--config", help="Twin TOML over the defaults."),
    twin: str | None = typer.Option(None, "--twin",
                                    help="The twin (default: the file's, else realistic): "
                                         + choices.described(choices.TWINS)),
    q0_factor: str | None = typer.Option(
        None, "--q0-factor", help="Filters' start Q = FACTOR x default_q(), or 'tuned' (the "
        "default: data/scenario.toml [q_tuning]; 0.1 is the paper's premise)."),
    signals: bool = typer.Option(False, "--signals", help="Also keep each run's signals."),
    out: Path = typer.Option(Path("runs/campaign"), "--out", help="Campaign folder."),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Address of a running Dask scheduler (tcp://HOST:PORT)."),
    workers: int | None = typer.Option(
        None, "--workers", help="Local worker processes (default: all cores)."),
    report: bool = typer.Option(True, "--report/--no-report", help="Write report.md + PNG."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Run a study (records x configurations x seeds x plant draws) and store every run."""
    from shaketable.campaign import definition as cdef
    from shaketable.campaign.engine import execute
    from shaketable.campaign.runs import expand
    from shaketable.campaign.store import ResultStore, check_store_target
    from shaketable.studies.records import default_jobs

    settings = cdef.load_definition(definition) if definition is not None else {}
    if definition is not None and not definition.is_file():
        raise ConfigError(f"campaign file {str(definition)!r} not found; check the path")
    if records is not None or suite is not None:  # the command line's records replace the file's
        settings.pop("records", None)
        settings.pop("suite", None)
    given = {"records": None if records is None else str(records), "suite": suite,
             "configs": configs, "seeds": seeds, "plant_draws": plant_draws,
             "duration_s": duration, "structure": structure,
             "config": None if config is None else str(config), "q0_factor": q0_factor}
    settings.update({k: v for k, v in given.items() if v is not None})
    if factorial:
        settings["factorial"] = True
    if signals:
        settings["signals"] = True
    if twin is not None:
        choices.require("--twin", twin, choices.TWINS)
        settings.setdefault("twin", {})["twin"] = twin
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: expected at least 1 process")
    if workers is not None and scheduler:
        raise ConfigError("--workers sizes the local cluster; with --scheduler the cluster's "
                          "own workers run the campaign: omit --workers")
    defn = cdef.build(settings)
    runs = expand(defn)
    # A campaign folder is resumed, not replaced: a new one, or a store, before the work.
    out = check_store_target(out, "--out")
    store = ResultStore(out).create()
    store.write_definition(json.dumps(defn.as_dict(), indent=1) + "\n")

    outcome = _execute_with_bar(execute, runs, store, scheduler, workers or default_jobs())
    report_path = None
    if report and outcome.runs_run + outcome.runs_skipped > 0:
        report_path = _report(store, runs, defn, out, outcome)
    summary = {"runs_total": outcome.runs_total, "runs_run": outcome.runs_run,
               "runs_skipped": outcome.runs_skipped, "failures": outcome.failures,
               "store": str(store.results_dir), "failures_dir": str(store.failures_dir),
               "report": None if report_path is None else str(report_path),
               "workers": outcome.workers, "wall_time_s": outcome.wall_time_s,
               "interrupted": outcome.interrupted}
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
    else:
        sys.stdout.write(
            f"{outcome.runs_run} runs done, {outcome.runs_skipped} already stored, "
            f"{outcome.failures} failed, of {outcome.runs_total}; store: {store.results_dir}\n")
        if report_path is not None:
            sys.stdout.write(f"report: {report_path}\n")
    for err in outcome.errors:
        sys.stderr.write(f"failed: {err}\n")
    if outcome.interrupted:
        sys.stderr.write(f"interrupted: the {outcome.runs_run} finished runs are in the store; "
                         "rerun the same command to continue\n")
        raise typer.Exit(130)
    if outcome.failures:
        sys.stderr.write(f"{outcome.failures} runs failed; their errors are in "
                         f"{store.failures_dir} (a rerun retries them)\n")
        raise typer.Exit(1)


def _execute_with_bar(execute, runs, store, scheduler, workers):
    from shaketable.cli._progress import Progress

    with Progress("campaign", unit="runs", phase="starting the workers") as bar:

        def progress(done: int, failed: int, total: int) -> None:
            bar.update(done=done, total=total, phase=f"{failed} failed,")

        return execute(runs, store, scheduler=scheduler, workers=workers, progress=progress)


def _report(store, runs, defn, out: Path, outcome) -> Path:
    from shaketable.report.campaign import write_campaign_report
    from shaketable.studies.q_tuning import q_label

    df = store.read({r.key for r in runs})
    configs = [c.name for c in defn.configurations]
    n_rec = df["record"].nunique() if len(df) else 0
    desc = [f"Records: {defn.source} ({n_rec} of {len(defn.records)} with results); "
            f"{len(configs)} configurations; {defn.seeds} seeds"
            f"{f'; {defn.plant_draws} plant draws' if defn.plant_draws else ''}; "
            f"{'whole records' if defn.duration_s is None else f'{defn.duration_s:g} s each'}; "
            f"filters start from R = {defn.r0_factor:g} x the truth, "
            f"Q = {q_label(defn.q0_factor)}.",
            f"Runs in the store: {len(df)} of {outcome.runs_total}; failures: "
            f"{len(store.failures())} (see failures/)."]
    write_campaign_report(df, configs, out, title="shaketable campaign", description=desc)
    return out / "report.md"
