"""The paper's comparison: build the jobs of a scenario, run them, measure costs, report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from shaketable.experiment.campaign import Job, fit_scale, resolve_records, run_jobs
from shaketable.experiment.scenarios import Scenario, paper_tables


def chattering_config_name(controller: str, estimator: str) -> str:
    """The configuration name of a Table 6 run, e.g. "SMC+AUKF"."""
    return f"{controller.upper()}+{estimator.upper()}"


def build_jobs(sc: Scenario, resolved: list, scales: dict[str, tuple[float, str]],
               seeds: int, duration_s: float) -> list[Job]:
    jobs: list[Job] = []
    for spec, motion, _ in resolved:
        if not motion:
            continue
        scale = scales[spec.key][0]
        for structure in (False, True):
            for cfg in sc.configs:
                for seed in range(seeds):
                    jobs.append(Job(spec.key, motion, structure, cfg.name, cfg.controller,
                                    cfg.estimator, seed, duration_s, scale, sc.r0_factor,
                                    sc.q0_factor, keep_signals=(seed == 0)))
        if spec.key == sc.chattering_record:
            # Table 6: the SMCs with the same estimator as the FSMC they are compared with.
            for ctrl in sc.chattering_controllers:
                name = chattering_config_name(ctrl, sc.chattering_estimator)
                for seed in range(seeds):
                    jobs.append(Job(spec.key, motion, False, name, ctrl,
                                    sc.chattering_estimator, seed, duration_s, scale,
                                    sc.r0_factor, sc.q0_factor))
    return jobs


def measure_costs(sc: Scenario, duration_s: float = 5.0) -> dict[str, float]:
    """Median microseconds per control step (estimator + controller) of each configuration."""
    from shaketable.experiment.config import load_config
    from shaketable.experiment.reference import prepare_reference
    from shaketable.experiment.runner import simulate
    from shaketable.experiment.timing import control_step_cost_us, recorded_inputs

    cfg = load_config()
    prep = prepare_reference("kobe", cfg, duration_s=duration_s)
    inputs = recorded_inputs(simulate(prep.reference, cfg))
    costs = {c.name: control_step_cost_us(c.controller, c.estimator, cfg, inputs)
             for c in sc.configs}
    return costs


def run_comparison(sc: Scenario, *, records_dir: Path | None, seeds: int | None,
                   duration_s: float | None, n_procs: int, out_dir: Path,
                   progress: Callable[[int, int, str], None] | None) -> dict[str, Any]:
    from shaketable.report.compare import build_report

    seeds = seeds or sc.seeds
    duration_s = duration_s or sc.duration_s
    resolved = resolve_records(sc.records, records_dir)
    notes = [note for _, _, note in resolved if not note.startswith("PEER file")]
    if records_dir is None:
        notes.append("no --records folder given: the paper's PEER records were not used "
                     "(give --records ../shared/motions)")
    used = [(s, m, n) for s, m, n in resolved if m]
    # The same record may stand in for two (both fall back to the built-in Kobe): run it once.
    seen: set[str] = set()
    unique = []
    for s, m, n in used:
        if m not in seen:
            seen.add(m)
            unique.append((s, m, n))
    scales = {s.key: fit_scale(m, duration_s) for s, m, _ in unique}
    jobs = build_jobs(sc, unique, scales, seeds, duration_s)
    done = 0

    def on_done(_r: dict[str, Any]) -> None:
        nonlocal done
        done += 1
        if progress:
            progress(done, len(jobs), "runs")

    if progress:
        progress(0, len(jobs), "runs")
    results = run_jobs(jobs, n_procs, on_done)
    if progress:
        progress(len(jobs), len(jobs), "costs")
    costs = measure_costs(sc)
    summary = build_report(sc, results, scales, costs, notes, paper_tables(), out_dir,
                           seeds=seeds, duration_s=duration_s,
                           records={s.key: m for s, m, _ in unique})
    summary["runs"] = len(jobs)
    return summary
