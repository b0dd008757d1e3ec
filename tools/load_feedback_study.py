"""FSMC+AUKF with each load feedback (none, filter, dob) against PID, on the realistic twin with
raw sensors for PID, on records outside the FEMA far-field suite, drawn plants, with and
without the 11.9 kg structure.

    python tools/load_feedback_study.py [--motions DIR] [--duration 20] [--plants 1 2 3]

Prints the Markdown table of docs/control.md ("Load feedback: measured"): x RMSE (mm) and the
acceleration NRMSE (%) in the lab's band (4th-order Butterworth 0.1-33 Hz applied forward and
backward to both signals, NRMSE against the band-passed reference's peak), "stop" for a safety
stop; then, for the observer's runs, how often its clamp bound and the drive's current limit
were reached. Records are read by path from DIR (default /work/shared/motions); none are copied.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import scipy.signal as sg

from shaketable.experiment.config import load_config
from shaketable.experiment.reference import prepare_reference
from shaketable.experiment.runner import simulate

BAND_HZ = (0.1, 33.0)
RUNS = (("pid", "none", "filter"), ("fsmc", "aukf", "none"), ("fsmc", "aukf", "filter"),
        ("fsmc", "aukf", "dob"))


def band_nrmse_pct(a: np.ndarray, a_ref: np.ndarray, fs_hz: float = 1000.0) -> float:
    sos = sg.butter(4, BAND_HZ, "bandpass", fs=fs_hz, output="sos")
    ab, rb = sg.sosfiltfilt(sos, a), sg.sosfiltfilt(sos, a_ref)
    return float(np.sqrt(np.mean((ab - rb) ** 2)) / np.max(np.abs(rb)) * 100.0)


def one(prep, cfg, controller: str, estimator: str, lf: str, structure: bool,
        plant: int | None, seed: int) -> dict:
    r = simulate(prep.reference, cfg, controller=controller, estimator=estimator,
                 structure=structure, seed=seed, plant_seed=plant, load_feedback=lf)
    x, xr = r["x_m"], r["x_ref_m"]
    out = {"x_mm": float(np.sqrt(np.mean((x - xr) ** 2)) * 1e3),
           "band_pct": band_nrmse_pct(r["a_m_s2"], r["a_ref_m_s2"]) if r.steps > 100
           else math.nan,
           "stop": bool(r.meta["safety_stop"])}
    if lf == "dob":
        bound = cfg.model.torque_constant_n_m_per_a * cfg.drive.current_limit_a
        if cfg.disturbance_observer.torque_bound_n_m > 0:
            bound = cfg.disturbance_observer.torque_bound_n_m
        tl = r["tload_hat_n_m"]
        out["clamped_pct"] = float(np.mean(np.abs(tl) >= bound * (1 - 1e-12)) * 100)
        out["ilimit_pct"] = float(np.mean(np.abs(r["iq_ref_a"]) >= cfg.drive.current_limit_a
                                          * (1 - 1e-9)) * 100)
        out["tl_rms"] = float(np.sqrt(np.mean(tl ** 2)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", type=Path, default=Path("/work/shared/motions"))
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--plants", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--config", type=Path, default=None)
    args = ap.parse_args()
    cfg = load_config(args.config)
    files = sorted(args.motions.glob("*.AT2"))
    if not files:
        raise SystemExit(f"error: no .AT2 records in {args.motions}; give --motions DIR")
    heads = [f"{c.upper()}+{e.upper() if e != 'none' else 'raw'} lf={lf}"
             if c != "pid" else "PID raw" for c, e, lf in RUNS]
    print(f"realistic twin, {args.duration:g} s from the start, seed {args.seed}; "
          "x RMSE mm / band a NRMSE %\n")
    print("| record | structure | plant | " + " | ".join(heads) + " |")
    print("|---|---|---|" + "---:|" * len(RUNS))
    notes = []
    for f in files:
        for structure in (False, True):
            prep = prepare_reference(str(f), cfg, structure=structure,
                                     duration_s=args.duration)
            for plant in args.plants:
                cells = []
                for c, e, lf in RUNS:
                    m = one(prep, cfg, c, e, lf, structure, plant, args.seed)
                    stop = " stop" if m["stop"] else ""
                    cells.append(f"{m['x_mm']:.3f} / {m['band_pct']:.1f}{stop}")
                    if lf == "dob":
                        notes.append(f"{f.stem} structure={structure} plant {plant}: "
                                     f"clamped {m['clamped_pct']:.2f} % of steps, current "
                                     f"limit {m['ilimit_pct']:.2f} %, rms "
                                     f"{m['tl_rms']:.3f} N m")
                print(f"| {f.stem} | {'yes' if structure else 'no'} | {plant} | "
                      + " | ".join(cells) + " |", flush=True)
    print()
    for n in notes:
        print(n)


if __name__ == "__main__":
    main()
