"""FSMC+AUKF with each load feedback (none, filter, dob) against PID, on the realistic twin with
raw sensors for PID, on records outside the FEMA far-field suite, drawn plants, with and
without the 11.9 kg structure.

    python tools/load_feedback_study.py --motions DIR [--duration 20] [--plants 1 2 3]
                                        [--dob-bandwidths 5 10 ...] [--only-sweep]
    python tools/load_feedback_study.py --standstill
    python tools/load_feedback_study.py --error-bands RECORD [--plants 2]

Prints the Markdown table of docs/control.md ("Load feedback: measured"): x RMSE (mm) and the
acceleration NRMSE (%) in the lab's band (``nrmse_acceleration_band_pct`` of metrics/band.py:
0.1-33 Hz, both signals band-passed forward and backward), "stop" for a safety
stop; then, for the observer's runs, how often its clamp bound and the drive's current limit
were reached. DIR holds the PEER records (.AT2) to play, e.g. the comparison's RSN1106 and
RSN558. ``--standstill`` measures the table at rest and moving slowly instead (3 s at rest, a
0.2 Hz 1 mm sine, rest again): FSMC+AUKF with and without the observer. ``--error-bands``
splits FSMC+AUKF's acceleration error on RECORD by frequency (Welch), with and without the
observer, bare and with the structure.
``--dob-bandwidths`` adds FSMC+AUKF columns with the observer's bandwidth fixed (a sensitivity
study; the default bandwidth is the rule's, docs/control.md). Records are read by path from
DIR; none are copied.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import scipy.signal as sg

from shaketable.output.summary import tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

BAND_HZ = (0.1, 33.0)
RUNS = (("pid", "none", "filter"), ("fsmc", "aukf", "none"), ("fsmc", "aukf", "filter"),
        ("fsmc", "aukf", "dob"))


def one(prep, cfg, controller: str, estimator: str, lf: str, structure: bool,
        plant: int | None, seed: int) -> dict:
    lf, _, f_bw = lf.partition("@")
    if f_bw:
        cfg = dataclasses.replace(cfg, disturbance_observer=dataclasses.replace(
            cfg.disturbance_observer, bandwidth_hz=float(f_bw)))
    r = simulate(prep.reference, cfg, controller=controller, estimator=estimator,
                 structure=structure, seed=seed, plant_seed=plant, load_feedback=lf)
    m = tracking_metrics(r, BAND_HZ)
    out = {"x_mm": m["rmse_displacement_mm"], "band_pct": m["nrmse_acceleration_band_pct"],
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


def standstill(cfg, seed: int) -> None:
    t = np.arange(0.0, 12.0, 1e-3)
    x = np.where((t > 3.0) & (t < 8.0), 1e-3 * np.sin(2 * np.pi * 0.2 * (t - 3.0)), 0.0)
    v = np.gradient(x, 1e-3)
    ref = SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))
    still = (t < 3.0) | (t > 8.5)
    print("FSMC+AUKF, realistic twin; at rest: x error um, a RMS m/s^2, torque RMS N m; "
          "moving: x error um")
    for plant in (None, 1, 2):
        for lf in ("none", "dob"):
            r = simulate(ref, cfg, controller="fsmc", estimator="aukf", seed=seed,
                         plant_seed=plant, load_feedback=lf)
            e = r["x_m"] - r["x_ref_m"]

            def rms(z):
                return float(np.sqrt(np.mean(z ** 2)))

            print(f"plant {plant} {lf:4s}{' stop' if r.meta['safety_stop'] else ''}: rest "
                  f"{rms(e[still]) * 1e6:.2f} um, {rms(r['a_m_s2'][still]):.3f} m/s^2, "
                  f"{rms(r['torque_cmd_n_m'][still]):.3f} N m; moving "
                  f"{rms(e[~still]) * 1e6:.2f} um", flush=True)


ERROR_BANDS_HZ = ((0.1, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, 33.0))


def error_bands(cfg, record: str, plant: int, duration: float, seed: int) -> None:
    sos = sg.butter(4, BAND_HZ, "bandpass", fs=1000.0, output="sos")
    print(f"{Path(record).stem}, plant {plant}: acceleration error by band, % of the "
          "band-passed reference's peak")
    print("| | " + " | ".join(f"{lo:g}-{hi:g} Hz" for lo, hi in ERROR_BANDS_HZ) + " |")
    print("|---|" + "---:|" * len(ERROR_BANDS_HZ))
    for structure in (False, True):
        prep = prepare_reference(record, cfg, structure=structure, duration_s=duration)
        for lf in ("none", "dob"):
            r = simulate(prep.reference, cfg, controller="fsmc", estimator="aukf",
                         structure=structure, seed=seed, plant_seed=plant, load_feedback=lf)
            peak = np.max(np.abs(sg.sosfiltfilt(sos, r["a_ref_m_s2"])))
            f, p = sg.welch(r["a_m_s2"] - r["a_ref_m_s2"], fs=1000.0, nperseg=4096)
            df = f[1] - f[0]
            cells = [np.sqrt(p[(f >= lo) & (f < hi)].sum() * df) / peak * 100.0
                     for lo, hi in ERROR_BANDS_HZ]
            print(f"| {'structure' if structure else 'bare'}, {lf} | "
                  + " | ".join(f"{c:.2f}" for c in cells) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motions", type=Path, default=None)
    ap.add_argument("--standstill", action="store_true")
    ap.add_argument("--error-bands", default=None, metavar="RECORD")
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--plants", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--config", type=Path, default=None)
    ap.add_argument("--dob-bandwidths", type=float, nargs="*", default=[])
    ap.add_argument("--only-sweep", action="store_true",
                    help="only the fixed-bandwidth observer columns")
    args = ap.parse_args()
    runs = () if args.only_sweep else RUNS
    runs += tuple(("fsmc", "aukf", f"dob@{f:g}") for f in args.dob_bandwidths)
    cfg = load_config(args.config)
    if args.standstill:
        standstill(cfg, args.seed)
        return
    if args.error_bands is not None:
        error_bands(cfg, args.error_bands, args.plants[0], args.duration, args.seed)
        return
    files = sorted(args.motions.glob("*.AT2")) if args.motions is not None else []
    if not files:
        raise SystemExit(f"error: --motions {args.motions}: expected a folder of .AT2 records; "
                         "give --motions DIR")
    heads = [f"{c.upper()}+{e.upper() if e != 'none' else 'raw'} lf={lf}"
             if c != "pid" else "PID raw" for c, e, lf in runs]
    print(f"realistic twin, {args.duration:g} s from the start, seed {args.seed}; "
          "x RMSE mm / band a NRMSE %\n")
    print("| record | structure | plant | " + " | ".join(heads) + " |")
    print("|---|---|---|" + "---:|" * len(runs))
    notes = []
    for f in files:
        for structure in (False, True):
            prep = prepare_reference(str(f), cfg, structure=structure,
                                     duration_s=args.duration)
            for plant in args.plants:
                cells = []
                for c, e, lf in runs:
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
