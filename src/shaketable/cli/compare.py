"""``shaketable compare``: the paper's evaluation (Tables 4-7, Figures 3-6) from runs."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import typer

from shaketable.errors import ConfigError


def compare(
    records: Path | None = typer.Option(
        None, "--records", help="Folder with the paper's PEER files (e.g. ../shared/motions)."),
    seeds: int | None = typer.Option(None, "--seeds", help="Seeds per configuration (default 5)."),
    duration: float | None = typer.Option(None, "--duration",
                                          help="Seconds of each record (default 30)."),
    jobs: int | None = typer.Option(None, "--jobs", help="Processes (default: all cores)."),
    scenario: Path | None = typer.Option(None, "--scenario", help="Scenario TOML to use."),
    out: Path = typer.Option(Path("runs/compare"), "--out", help="Report folder."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Run every record x structure x configuration x seed and write the report."""
    from shaketable.experiment.campaign import default_jobs
    from shaketable.experiment.comparison import run_comparison
    from shaketable.experiment.scenarios import load_scenario

    sc = load_scenario(scenario)
    if seeds is not None and seeds < 1:
        raise ConfigError(f"--seeds {seeds}: expected at least 1; give a positive count")
    if duration is not None and duration <= 0:
        raise ConfigError(f"--duration {duration}: expected a positive number of seconds")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected at least 1 process")
    if records is not None and not records.is_dir():
        raise ConfigError(f"--records {str(records)!r} is not a folder; check the path")
    n_jobs = jobs or default_jobs()

    started = time.perf_counter()
    progress_cb = None
    bar_ctx = None
    if sys.stderr.isatty():
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        bar_ctx = Progress(TextColumn("[bold]comparison[/] {task.description}"), BarColumn(),
                           MofNCompleteColumn(), TimeElapsedColumn(),
                           console=Console(stderr=True), transient=True)
    if bar_ctx is not None:
        with bar_ctx as bar:
            task = bar.add_task("runs", total=None)

            def progress_cb(done: int, total: int, label: str) -> None:
                bar.update(task, completed=done, total=total, description=label)

            summary = run_comparison(sc, records_dir=records, seeds=seeds,
                                     duration_s=duration, n_procs=n_jobs, out_dir=out,
                                     progress=progress_cb)
    else:
        summary = run_comparison(sc, records_dir=records, seeds=seeds, duration_s=duration,
                                 n_procs=n_jobs, out_dir=out, progress=None)
    summary["wall_time_s"] = time.perf_counter() - started
    if as_json:
        from shaketable.experiment.output import json_safe

        keys = ("rows", "chattering", "cost_us", "report", "notes", "wall_time_s")
        sys.stdout.write(json.dumps(json_safe({k: summary[k] for k in keys})) + "\n")
    else:
        sys.stdout.write(f"report: {summary['report']}\n")
        for note in summary["notes"]:
            sys.stdout.write(f"note: {note}\n")
        sys.stdout.write(f"{len(summary['rows'])} rows, {summary['runs']} runs in "
                         f"{summary['wall_time_s']:.1f} s\n")
