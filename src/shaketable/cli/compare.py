"""``shaketable compare``: the paper's evaluation (Tables 4-7, Figures 3-6) from runs."""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import typer

from shaketable import choices
from shaketable.errors import ConfigError


def compare(
    records: Path | None = typer.Option(
        None, "--records", help="Folder with the paper's PEER files (e.g. ../shared/motions)."),
    seeds: int | None = typer.Option(None, "--seeds", help="Seeds per configuration (default 5)."),
    duration: float | None = typer.Option(
        None, "--duration",
        help="Seconds of each record (default 30; a shorter record is played whole)."),
    jobs: int | None = typer.Option(None, "--jobs", help="Processes (default: all cores)."),
    scenario: Path | None = typer.Option(None, "--scenario", help="Scenario TOML to use."),
    twin: str = typer.Option("realistic", "--twin", help=choices.described(choices.TWINS)),
    q0_factor: str | None = typer.Option(
        None, "--q0-factor", help="Filters' start Q = FACTOR x default_q(), or 'tuned' "
        "(default: the scenario's, the tuned [q_tuning] value; 0.1 is the paper's premise)."),
    faults: bool = typer.Option(
        False, "--faults", help="Add the fault study (the scenario's [fault_study]: each "
        "fault x configuration on a record outside the comparison) to the report."),
    out: Path = typer.Option(Path("runs/compare"), "--out", help="Report folder."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
) -> None:
    """Run every record x structure x configuration x seed and write the report."""
    from shaketable.studies.records import default_jobs
    from shaketable.studies.scenarios import load_scenario

    started = time.perf_counter()
    sc = load_scenario(scenario)
    if q0_factor is not None:
        import dataclasses

        from shaketable.studies.q_tuning import resolve_q0_factor

        sc = dataclasses.replace(sc, q0_factor=resolve_q0_factor(q0_factor, "--q0-factor"))
    if seeds is not None and seeds < 1:
        raise ConfigError(f"--seeds {seeds}: expected at least 1; give a positive count")
    if duration is not None and not 0 < duration < math.inf:
        raise ConfigError(f"--duration {duration}: expected a positive, finite number of "
                          "seconds; give e.g. --duration 20")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs {jobs}: expected at least 1 process")
    choices.require("--twin", twin, choices.TWINS)
    _check_records(records, sc)
    from shaketable.output.folders import ResultFolder

    folder = ResultFolder(out, "--out", known=REPORT_FILES)  # checked before the runs
    n_jobs = jobs or default_jobs()
    if records is None:
        sys.stderr.write(_NO_RECORDS.format(", ".join(s.peer_file for s in sc.records)))
    from shaketable.campaign.comparison import ComparisonInterrupted

    with folder:
        tmp = folder.begin()
        _carry_store(folder.path, tmp)
        try:
            summary = _run(sc, records, seeds, duration, n_jobs, tmp, twin, faults)
        except ComparisonInterrupted as stop:
            # The finished runs are the partial result: the folder holds the store without a
            # report, marked partial; the same command continues from it.
            (tmp / PARTIAL).write_text(json.dumps({
                "partial": True, "runs_finished": stop.runs_run + stop.runs_skipped,
                "runs_total": stop.runs_total}) + "\n")
            folder.commit()
            sys.stderr.write(f"interrupted: {stop.runs_run + stop.runs_skipped} of "
                             f"{stop.runs_total} runs are kept in {folder.path / 'results'}, "
                             f"no report yet ({PARTIAL}); rerun the same command to "
                             "continue\n")
            raise typer.Exit(130) from None
        folder.commit()
    # The report was written in the temporary folder, now moved to ``out``.
    summary["report"] = str(folder.path / Path(summary["report"]).relative_to(tmp))
    _print(summary, started, as_json)
    if folder.interrupted_late:
        sys.stderr.write(f"interrupted after the report was complete: kept in {folder.path}\n")
        raise typer.Exit(130)


# What a report folder holds: a previous folder with anything else in it is not replaced.
PARTIAL = "partial.json"  # an interrupted comparison's folder: its store, no report
REPORT_FILES = frozenset({"report.md", "report.html", "results.json", "figures", "results",
                          "failures", "signals", "drives", PARTIAL})
# The campaign store's folders a rerun starts from (campaign/store.py): runs and iterated
# drives already done are reused by key, failures are retried.
STORE_DIRS = ("results", "signals", "drives")


def _carry_store(previous: Path, tmp: Path) -> None:
    """Copy the previous report's store into the new folder, so the rerun skips what is done
    (the folder is still replaced whole, and a run's key holds everything that decides it)."""
    import shutil

    for name in STORE_DIRS:
        src = previous / name
        if src.is_dir():
            shutil.copytree(src, tmp / name)


_NO_RECORDS = ("warning: no --records folder given: the paper's PEER records ({}) are replaced "
               "by built-in stand-ins, so the report is not the paper's case; give --records "
               "../shared/motions\n")


def _check_records(records: Path | None, sc) -> None:
    """--records, when given, must hold every PEER file of the scenario (no silent stand-in)."""
    if records is None:
        return
    wanted = [spec.peer_file for spec in sc.records]
    if not records.is_dir():
        raise ConfigError(f"--records {str(records)!r} is not a folder: expected the folder "
                          f"holding {', '.join(wanted)}; check the path")
    missing = [name for name in wanted if not (records / name).is_file()]
    if missing:
        raise ConfigError(f"--records {str(records)!r} lacks {', '.join(missing)}: expected "
                          "the paper's PEER NGA-West2 files there; download them from PEER "
                          "into that folder, or omit --records to use built-in stand-ins")


def _run(sc, records: Path | None, seeds: int | None, duration: float | None, n_jobs: int,
         out: Path, twin: str = "realistic", faults: bool = False) -> dict:
    from shaketable.campaign.comparison import run_comparison
    from shaketable.cli._progress import Progress

    with Progress("compare", unit="runs", phase="starting the runs") as bar:

        def progress_cb(done: int, total: int, label: str) -> None:
            bar.update(done=done, total=total, phase=label)

        return run_comparison(sc, records_dir=records, seeds=seeds, duration_s=duration,
                              n_procs=n_jobs, out_dir=out, progress=progress_cb, twin=twin,
                              faults=faults)


def _print(summary: dict, started: float, as_json: bool) -> None:
    summary["wall_time_s"] = time.perf_counter() - started
    if as_json:
        from shaketable.output.files import json_safe

        keys = ("rows", "chattering", "cost_us", "report", "notes", "lab", "iterations",
                "fault_study", "wall_time_s")
        sys.stdout.write(json.dumps(json_safe({k: summary[k] for k in keys})) + "\n")
    else:
        sys.stdout.write(f"report: {summary['report']}\n")
        for note in summary["notes"]:
            sys.stdout.write(f"note: {note}\n")
        sys.stdout.write(f"{len(summary['rows'])} rows, {summary['runs']} runs in "
                         f"{summary['wall_time_s']:.1f} s\n")
