"""A campaign: many runs of the twin (records x structure x configurations x seeds) in parallel.

Each job is a plain, picklable description; a worker process prepares the reference (cached per
process), runs the loop and returns metrics, plus the signals needed for figures when asked.
Results come back as they finish, so a progress bar can follow and an interrupt keeps what is
done.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.experiment.scenarios import RecordSpec

FIGURE_SIGNALS = ("t_s", "x_ref_m", "x_m", "v_ref_m_s", "v_m_s", "a_ref_m_s2", "a_m_s2")


@dataclass(frozen=True)
class Job:
    record: str  # the scenario's record key
    motion: str  # file path or built-in name
    structure: bool
    config: str  # configuration name (e.g. "FSMC+AUKF")
    controller: str
    estimator: str
    seed: int
    duration_s: float
    scale: float
    r0_factor: float
    q0_factor: float
    keep_signals: bool = False
    config_path: str | None = None


def resolve_records(records: Iterable[RecordSpec], records_dir: Path | None
                    ) -> list[tuple[RecordSpec, str, str]]:
    """(spec, motion, note) per record: the PEER file in ``records_dir``, else the fallback."""
    where = str(records_dir) if records_dir is not None else "no --records folder"
    out = []
    for spec in records:
        path = records_dir / spec.peer_file if records_dir is not None else None
        if path is not None and path.is_file():
            out.append((spec, str(path), f"PEER file {path}"))
        elif spec.fallback:
            out.append((spec, spec.fallback,
                        f"{spec.peer_file} absent ({where}); built-in {spec.fallback!r} used"))
        else:
            out.append((spec, "", f"{spec.peer_file} absent ({where}); record skipped"))
    return out


@lru_cache(maxsize=8)
def _reference(motion: str, structure: bool, duration_s: float, scale: float,
               config_path: str | None):
    from shaketable.experiment.config import load_config
    from shaketable.experiment.reference import prepare_reference

    cfg = load_config(config_path)
    return cfg, prepare_reference(motion, cfg, structure=structure, duration_s=duration_s,
                                  scale=scale)


def fit_scale(motion: str, duration_s: float, config_path: str | None = None
              ) -> tuple[float, str]:
    """The factor that fits the record on the table with the structure (the stricter case).

    Bare and structure runs of one record use the same factor, so their errors compare.
    """
    from shaketable.experiment.config import load_config
    from shaketable.experiment.reference import prepare_reference

    prep = prepare_reference(motion, load_config(config_path), structure=True,
                             duration_s=duration_s)
    return prep.scale_factor, prep.binding_limit


def run_job(job: Job) -> dict[str, Any]:
    """Run one job; returns its description, metrics and (optionally) signals for figures."""
    from shaketable.experiment.runner import simulate
    from shaketable.experiment.summary import command_metrics, tracking_metrics
    from shaketable.metrics.spectra import pga_ratio, spectrum_match

    cfg, prep = _reference(job.motion, job.structure, job.duration_s, job.scale,
                           job.config_path)
    result = simulate(prep.reference, cfg, controller=job.controller, estimator=job.estimator,
                      structure=job.structure, seed=job.seed,
                      estimator_init={"r0_factor": job.r0_factor, "q0_factor": job.q0_factor},
                      meta={"motion": prep.motion})
    spec = spectrum_match(result["a_m_s2"], result["a_ref_m_s2"], 1e-3)
    out: dict[str, Any] = {
        "job": asdict(job),
        "metrics": {**tracking_metrics(result), **command_metrics(result),
                    "spectrum_within_10pct_pct": spec["share_within_band_pct"],
                    "pga_ratio": pga_ratio(result["a_m_s2"], result["a_ref_m_s2"])},
        "spectrum": {k: spec[k] for k in ("periods_s", "psa_reference_m_s2",
                                           "psa_achieved_m_s2")},
        "safety_stop": result.meta["safety_stop"],
        "steps": result.steps,
        "wall_time_s": result.meta["wall_time_s"],
        "wall_per_step_us": 1e6 * result.meta["wall_time_s"] / max(result.steps, 1),
    }
    if job.keep_signals:
        out["signals"] = {k: np.asarray(result[k], dtype=np.float32) for k in FIGURE_SIGNALS}
    return out


def run_jobs(jobs: list[Job], n_procs: int,
             on_done: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run ``jobs`` over ``n_procs`` processes (1: in this process); results in job order."""
    results: dict[int, dict[str, Any]] = {}
    if n_procs <= 1:
        for i, job in enumerate(jobs):
            results[i] = run_job(job)
            if on_done:
                on_done(results[i])
        return [results[i] for i in range(len(jobs))]
    with ProcessPoolExecutor(max_workers=n_procs) as pool:
        futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
        pending = set(futures)
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    results[futures[fut]] = fut.result()
                    if on_done:
                        on_done(results[futures[fut]])
        except KeyboardInterrupt:
            for fut in pending:
                fut.cancel()
            raise
    return [results[i] for i in sorted(results)]


def default_jobs() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))
