"""The paper's comparison as one campaign: the scenario's runs on the campaign engine (Dask, the
Parquet store in the report folder, so a rerun skips what is done), then costs and the report.

The configurations with ``drive = "iterated"`` play the drive a lab iterates for each record
before the test (campaign/iteration.py): identified and iterated on the same twin and record,
on the scenario's [iteration] seeds (not the evaluation seeds), judged against the record.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from shaketable.campaign.runs import RunSpec, conf_twin_options, config_digest, motion_identity
from shaketable.studies.records import resolve_records
from shaketable.studies.scenarios import (
    METRIC_KEYS,
    Scenario,
    chattering_config_name,
    paper_tables,
)


def build_runs(sc: Scenario, used: list, seeds: int, duration_s: float,
               twin: str = "realistic") -> list[RunSpec]:
    """Record x structure x configuration x seed, and Table 6's SMC runs; seed 0 keeps its
    signals for the figures. The scale fits each record with the structure (references.py)."""
    digest = config_digest(None)
    common = {"duration_s": duration_s, "scale": None, "r0_factor": sc.r0_factor,
              "q0_factor": sc.q0_factor, "config_digest": digest,
              "twin_options": {"twin": twin}, "band_hz": sc.band_hz,
              "chattering_window_s": sc.chattering_window_s}
    it = sc.iteration
    iteration = {"seed": it.seed, "levels": list(it.levels), "iterations": it.iterations}
    if it.identify_s is not None:  # only then: the default's keys stay as they are
        iteration["identify_s"] = it.identify_s
    runs: list[RunSpec] = []
    for spec, motion, _ in used:
        ident = motion_identity(motion)
        for structure in (False, True):
            for cfg in sc.configs:
                for seed in range(seeds):
                    runs.append(RunSpec(spec.key, motion, ident, structure, cfg.name,
                                        cfg.controller, cfg.estimator, seed,
                                        keep_signals=(seed == 0),
                                        iteration=iteration if cfg.drive == "iterated" else {},
                                        **{**common, "twin_options": conf_twin_options(
                                            common["twin_options"], cfg)}))
        if spec.key == sc.chattering_record:
            # Table 6: the SMCs with the same estimator as the FSMC they are compared with.
            for ctrl in sc.chattering_controllers:
                name = chattering_config_name(ctrl, sc.chattering_estimator)
                for seed in range(seeds):
                    runs.append(RunSpec(spec.key, motion, ident, False, name, ctrl,
                                        sc.chattering_estimator, seed, **common))
    return runs


def stored_results(store, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """The stored rows of ``runs`` in the shape the report reads (job, metrics, spectrum...)."""
    df = store.read({r.key for r in runs})
    by_key = {row["run_key"]: row for row in df.to_dict("records")} if len(df) else {}
    out = []
    for r in runs:
        row = by_key.get(r.key)
        if row is None:  # failed: listed in the notes
            continue
        res: dict[str, Any] = {
            # The names of this scenario (a run shared with another campaign keeps its own).
            "job": {"record": r.record, "motion": r.motion, "structure": r.structure,
                    "config": r.config, "controller": r.controller, "estimator": r.estimator,
                    "seed": r.seed, "duration_s": r.duration_s,
                    "scale": float(row["scale_factor"]), "drive_key": r.drive_key},
            "metrics": {k: row.get(k) for k in METRIC_KEYS},
            "spectrum": {k: list(row[k]) for k in ("periods_s", "psa_reference_m_s2",
                                                   "psa_achieved_m_s2")},
            "safety_stop": row.get("safety_stop") or None,
            "binding_limit": str(row["binding_limit"]),
            "steps": int(row["steps"]), "wall_time_s": float(row["wall_time_s"]),
            "wall_per_step_us": float(row["wall_per_step_us"]),
        }
        sig = store.signals(r.key) if r.keep_signals else None
        if sig is not None:
            res["signals"] = sig
        out.append(res)
    return out


def iterated_drives(store, runs: list[RunSpec]) -> list[dict[str, Any]]:
    """The stored iteration summary of each iterated drive the runs played, once each."""
    out, seen = [], set()
    for r in runs:
        if r.drive_key is None or r.drive_key in seen:
            continue
        seen.add(r.drive_key)
        res = store.read_drive(r.drive_key)
        if res is not None:
            out.append({**res.summary, "record": r.record, "config": r.config,
                        "structure": r.structure, "drive_file": str(store.drive_path(
                            r.drive_key))})
    return out


def measure_costs(sc: Scenario, duration_s: float = 5.0) -> dict[str, float]:
    """Median microseconds per control step (estimator + controller) of each configuration;
    an iterated drive changes the reference, not the step, so those rows have no cost of their
    own (their offline iteration's wall time is in the report's iteration table)."""
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference
    from shaketable.sim.runner import simulate
    from shaketable.sim.timing import control_step_cost_us, recorded_inputs

    cfg = load_config()
    prep = prepare_reference("kobe", cfg, duration_s=duration_s)
    inputs = recorded_inputs(simulate(prep.reference, cfg))
    costs = {c.name: control_step_cost_us(c.controller, c.estimator, cfg, inputs)
             for c in sc.configs if c.drive == "record"}
    return costs


class ComparisonInterrupted(Exception):  # noqa: N818 (an outcome, not an error)
    """A signal ended the comparison's runs: those finished are in the store, no report."""

    def __init__(self, runs_run: int, runs_skipped: int, runs_total: int) -> None:
        super().__init__(f"{runs_run} runs finished, {runs_skipped} reused, of {runs_total}")
        self.runs_run, self.runs_skipped, self.runs_total = runs_run, runs_skipped, runs_total


def run_comparison(sc: Scenario, *, records_dir: Path | None, seeds: int | None,
                   duration_s: float | None, n_procs: int, out_dir: Path,
                   progress: Callable[[int, int, str], None] | None,
                   scheduler: str | None = None, twin: str = "realistic",
                   faults: bool = False) -> dict[str, Any]:
    """The comparison's runs, costs and report in ``out_dir``; ``faults``: with the scenario's
    fault study (studies/fault_study.py) as a section of the report."""
    from shaketable.campaign.engine import execute
    from shaketable.campaign.store import ResultStore
    from shaketable.report.compare import build_report

    seeds = seeds or sc.seeds
    duration_s = duration_s or sc.duration_s
    resolved = resolve_records(sc.records, records_dir)
    notes = [note for _, _, note in resolved if not note.startswith("PEER file")]
    if records_dir is None:
        notes.append("no --records folder given: the paper's PEER records were not used "
                     "(give --records ../shared/motions)")
    # The same record may stand in for two (both fall back to the built-in Kobe): run it once.
    seen: set[str] = set()
    unique = []
    for s, m, n in resolved:
        if m and m not in seen:
            seen.add(m)
            unique.append((s, m, n))
    runs = build_runs(sc, unique, seeds, duration_s, twin)
    notes.append(f"twin: {twin} (docs/model.md; --twin ideal gives the rigid twin of the "
                 "earlier reports)")
    store = ResultStore(out_dir)
    bar = None if progress is None else (lambda done, _failed, total: progress(done, total,
                                                                              "runs"))
    outcome = execute(runs, store, scheduler=scheduler, workers=n_procs, progress=bar)
    if outcome.interrupted:
        raise ComparisonInterrupted(outcome.runs_run, outcome.runs_skipped, outcome.runs_total)
    if outcome.runs_skipped:
        # (the store is copied from the previous report in --out, so not named by its path)
        notes.append(f"{outcome.runs_skipped} of {outcome.runs_total} runs were already in "
                     "the report folder's store and were reused")
    failed = [f for f in store.failures() if f["run_key"] in {r.key for r in runs}]
    if failed:
        notes.append(f"{len(failed)} runs failed and are missing from the tables (errors in "
                     f"{store.failures_dir}); first: {failed[0]['error']}")
    results = stored_results(store, runs)
    scales: dict[str, tuple[float, str]] = {}
    for res in results:  # the factor and binding limit each record was played at
        scales.setdefault(res["job"]["record"], (res["job"]["scale"], res["binding_limit"]))
    if progress:
        progress(len(runs), len(runs), "costs")
    from shaketable.output.folders import signals_held

    with signals_held() as received:  # Numba's compiler breaks when a signal cuts it short
        costs = measure_costs(sc)
    if received:
        raise ComparisonInterrupted(outcome.runs_run, outcome.runs_skipped, outcome.runs_total)
    study = None
    if faults:
        from shaketable.sim.config import load_config
        from shaketable.studies.fault_study import run_fault_study

        study = run_fault_study(sc.fault_study, load_config(), sc.q0_factor, twin,
                                None if progress is None
                                else (lambda done, total: progress(done, total, "fault study")))
    summary = build_report(sc, results, scales, costs, notes, paper_tables(),
                           out_dir, seeds=seeds, duration_s=duration_s,
                           records={s.key: m for s, m, _ in unique},
                           iterations=iterated_drives(store, runs), fault_study=study)
    summary["runs"] = len(runs)
    summary["outcome"] = {"runs_total": outcome.runs_total, "runs_run": outcome.runs_run,
                          "runs_skipped": outcome.runs_skipped, "failures": outcome.failures,
                          "store": str(store.results_dir)}
    return summary

