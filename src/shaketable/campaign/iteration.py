"""The iterated drive of a campaign's runs, as two Dask tasks ahead of the runs that play it.

A lab identifies the table once per setup (controller, specimen) with a low-level random run,
then iterates the drive for each record before the test (docs/workflow.md). The campaign
does the same: ``identify_task`` once per ``RunSpec.identify_key``, ``iterate_task`` once per
``RunSpec.drive_key`` (the record's reference and the identified response), and every seed's
``run_task`` then plays the drive. Both run on the seeds of ``spec.iteration`` (identification
and pass k on seed + k), which the scenario keeps apart from the evaluation seeds, so a drive is
never judged on the noise realisation it was iterated on. The settings are those of
``shaketable iterate`` (lab.iterate.IterationSettings) except the levels and the number of
iterations, which the scenario states.

Errors are returned, not raised (as run_task does): a failed identification or iteration
becomes a failure of each run that needed it, with the reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from shaketable.campaign.references import ShippedReference
from shaketable.campaign.runs import RunSpec

CONTROL_DT_S = 1e-3


@dataclass(frozen=True)
class IdentifyResult:
    frf: Any = None  # lab.frf.FRF, drive acceleration -> achieved acceleration
    wall_time_s: float = 0.0
    error: str | None = None


@dataclass(frozen=True)
class DriveResult:
    drive: Any = None  # lab.drive_file.Drive: the best drive and its target (the reference)
    summary: dict[str, Any] = field(default_factory=dict)  # per-pass history, band, costs
    error: str | None = None


def run_options(spec: RunSpec) -> dict[str, Any]:
    """The simulate() keywords of the spec's runs: twin, plant, the filters' start."""
    options = {**spec.twin_options,
               "estimator_init": {"r0_factor": spec.r0_factor, "q0_factor": spec.q0_factor}}
    if spec.plant_seed is not None:
        options["plant_seed"] = spec.plant_seed
    return options


def identify_task(spec: RunSpec, cfg: Any) -> IdentifyResult:
    """The table's response under the spec's controller and estimator, with its specimen."""
    from shaketable.lab.identify import DEFAULT_DURATION_S, identify

    started = time.perf_counter()
    try:
        ident = identify(cfg, controller=spec.controller, estimator=spec.estimator,
                         structure=spec.structure, seed=int(spec.iteration["seed"]),
                         duration_s=float(spec.iteration.get("identify_s",
                                                             DEFAULT_DURATION_S)),
                         options=run_options(spec))
    except Exception as exc:
        return IdentifyResult(error=f"identification: {type(exc).__name__}: {exc}")
    return IdentifyResult(ident.frf_a, time.perf_counter() - started)


def iterate_task(spec: RunSpec, ref: ShippedReference, cfg: Any, ident: IdentifyResult
                 ) -> DriveResult:
    """The drive iterated for ``ref`` (level 1 is the reference itself), its history."""
    if ident.error is not None:
        return DriveResult(error=ident.error)
    started = time.perf_counter()
    try:
        return _iterate(spec, ref, cfg, ident, started)
    except Exception as exc:
        return DriveResult(error=f"iteration: {type(exc).__name__}: {exc}")


def _iterate(spec: RunSpec, ref: ShippedReference, cfg: Any, ident: IdentifyResult,
             started: float) -> DriveResult:
    from shaketable.lab.drive_file import Drive, Triple
    from shaketable.lab.iterate import IterationSettings, iterate_drive

    seed = int(spec.iteration["seed"])
    levels = tuple(float(v) for v in spec.iteration["levels"])
    settings = IterationSettings(levels=levels, iterations=int(spec.iteration["iterations"]))
    target = Triple(ref.x_m, ref.v_m_s, ref.a_m_s2, CONTROL_DT_S)
    outcome = iterate_drive(target, ident.frf, cfg, settings,
                            run_kw={"controller": spec.controller, "estimator": spec.estimator,
                                    "structure": spec.structure, "options": run_options(spec)},
                            seed=seed, baseline=False)
    if outcome.best_drive is None:
        return DriveResult(error="iteration produced no drive")
    attrs = {"target_name": ref.motion, "target_scale": ref.scale_factor,
             "binding_limit": ref.binding_limit, "controller": spec.controller,
             "estimator": spec.estimator, "structure": spec.structure, "seed": seed,
             "level": levels[-1], "iteration": outcome.best_pass}
    summary = {"record": spec.record, "config": spec.config, "structure": spec.structure,
               "controller": spec.controller, "estimator": spec.estimator,
               "iteration": dict(spec.iteration), "history": outcome.history,
               "best_pass": outcome.best_pass,
               "band_hz": list(outcome.band_hz) if outcome.band_hz else None,
               "identify_wall_time_s": ident.wall_time_s,
               "iterate_wall_time_s": time.perf_counter() - started}
    # the scenario's last level is 1 (checked there), so the target is the reference itself
    return DriveResult(Drive(outcome.best_drive, target.scaled(levels[-1]), attrs), summary)
