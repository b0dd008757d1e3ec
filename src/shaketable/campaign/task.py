"""One run on a worker: simulate, measure, return a flat row (configuration + metrics).

The metrics are those of ``shaketable run --json`` (output/summary.py) plus the response
spectrum match and the PGA ratio of the comparison. A run on an iterated drive plays the drive
and is measured against the record, as ``shaketable run --drive`` is. An error inside the run
is returned as a row with its message and traceback rather than raised, so one bad run never
looks like a dead worker to the scheduler (which would retry it elsewhere and count it against
the worker).
"""

from __future__ import annotations

import datetime as dt
import inspect
import os
import socket
import traceback
from typing import Any

import numpy as np

from shaketable.campaign.iteration import DriveResult
from shaketable.campaign.references import ShippedReference
from shaketable.campaign.runs import RunSpec
from shaketable.metrics import TABLE6_WINDOW_S

FIGURE_SIGNALS = ("t_s", "x_ref_m", "x_m", "v_ref_m_s", "v_m_s", "a_ref_m_s2", "a_m_s2")
CONTROL_DT_S = 1e-3


def config_columns(spec: RunSpec) -> dict[str, Any]:
    """The run's configuration as store columns (twin options as one JSON text)."""
    import json

    d = spec.as_dict()
    d.pop("keep_signals")
    d["twin_options"] = json.dumps(spec.twin_options, sort_keys=True)
    # JSON text too: Parquet has no struct without fields (the record's runs have none)
    d["iteration"] = json.dumps(spec.iteration, sort_keys=True)
    return {"run_key": spec.key, "drive_key": spec.drive_key or "", **d}


def run_task(spec: RunSpec, ref: ShippedReference, cfg, drive: DriveResult | None = None
             ) -> dict[str, Any]:
    """Run ``spec`` on the shipped reference, or on ``drive`` (its iterated drive) judged against
    the reference; {"row": ..., "signals": ...} or {"error": ...}."""
    if spec.iteration and (drive is None or drive.drive is None):
        why = drive.error if drive is not None else "no drive was given to the run"
        return {"error": f"iterated drive: {why}", "traceback": "", "worker": _where()}
    try:
        return _run(spec, ref, cfg, drive)
    except Exception as exc:  # reported, stored as a failure, never dropped
        return {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc(),
                "worker": _where()}


def _where() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _run(spec: RunSpec, ref: ShippedReference, cfg, drive: DriveResult | None
         ) -> dict[str, Any]:
    from shaketable.metrics.spectra import pga_ratio, spectrum_match
    from shaketable.output.summary import (
        command_metrics,
        estimation_metrics,
        tracking_metrics,
    )
    from shaketable.sim.runner import simulate

    extra = dict(spec.twin_options)
    if spec.plant_seed is not None:
        # Checked at definition time too; again here, since a worker may run other code.
        if "plant_seed" not in inspect.signature(simulate).parameters:
            raise TypeError("this worker's simulate() takes no plant_seed; update shaketable")
        extra["plant_seed"] = spec.plant_seed
    played = ref if drive is None or drive.drive is None else drive.drive.drive
    result = simulate(played, cfg, controller=spec.controller, estimator=spec.estimator,
                      structure=spec.structure, seed=spec.seed,
                      estimator_init={"r0_factor": spec.r0_factor, "q0_factor": spec.q0_factor},
                      meta={"motion": ref.motion}, **extra)
    if drive is not None and drive.drive is not None:
        from shaketable.lab.drive_file import retarget

        # every metric below then compares with the record (the drive's target), not the drive
        retarget(result, drive.drive)
    spec_m = spectrum_match(result["a_m_s2"], result["a_ref_m_s2"], CONTROL_DT_S)
    row: dict[str, Any] = {
        **config_columns(spec),
        "motion_name": ref.motion, "scale_factor": ref.scale_factor,
        "binding_limit": ref.binding_limit,
        **tracking_metrics(result, spec.band_hz or cfg.evaluation.band_hz),
        **estimation_metrics(result),
        **command_metrics(result, spec.chattering_window_s or TABLE6_WINDOW_S,
                          record_end_s=ref.record_end_s),
        "spectrum_within_10pct_pct": spec_m["share_within_band_pct"],
        "pga_ratio": pga_ratio(result["a_m_s2"], result["a_ref_m_s2"]),
        "periods_s": spec_m["periods_s"], "psa_reference_m_s2": spec_m["psa_reference_m_s2"],
        "psa_achieved_m_s2": spec_m["psa_achieved_m_s2"],
        "safety_stop": result.meta["safety_stop"] or "", "partial": result.meta["partial"],
        "steps": result.steps, "steps_planned": result.meta["steps_planned"],
        "wall_time_s": result.meta["wall_time_s"],
        "wall_per_step_us": 1e6 * result.meta["wall_time_s"] / max(result.steps, 1),
        "worker": _where(), "finished_utc": dt.datetime.now(dt.UTC).isoformat(),
    }
    out: dict[str, Any] = {"row": row}
    if spec.keep_signals:
        out["signals"] = {k: np.asarray(result[k], dtype=np.float32) for k in FIGURE_SIGNALS}
    return out
