"""The estimators side by side on one record outside the comparison (docs/estimation.md).

    python tools/anchors_table.py [--motion imperial-valley-h-e11140] [--duration 30]
        [--seeds 3] [--q0-factor 0.1] [--r0-factor 10] [--twin realistic]

FSMC on the twin with every filter (the paper's four, the paper's law as written, Sage-Husa,
VB-AKF), all started from the same R and Q (default: the comparison's start, data/scenario.toml
[filters]); one Markdown row per filter: means over the seeds of the table's tracking RMSE, the
estimate's RMSE against the twin's truth, NEES (4 states) and NIS per channel with their 95 %
bands, and how many runs a limit switch stopped. A stopped run's figures are left out of the
means (its estimate has left the table); "-" when every run stopped. The worst seed's
estimate error is shown beside the mean, since one seed losing its estimate dominates a mean.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from shaketable.errors import ConfigError
from shaketable.output.summary import estimation_metrics, tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

FILTERS = ("ekf", "ukf", "aekf", "aukf", "aekf-paper", "aukf-paper", "sage-husa", "vb-akf")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="imperial-valley-h-e11140")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seeds", type=int, default=3)
    # the paper's premise, as docs/estimation.md's first anchors table; its second gives 3.162
    ap.add_argument("--q0-factor", type=float, default=0.1)
    ap.add_argument("--r0-factor", type=float, default=10.0)
    ap.add_argument("--twin", default="realistic")
    ap.add_argument("--estimators", default=",".join(FILTERS))
    args = ap.parse_args(argv)
    try:
        if args.seeds < 1:
            raise ConfigError(f"--seeds {args.seeds}: expected >= 1")
        cfg = load_config()
        prep = prepare_reference(args.motion, cfg, duration_s=args.duration)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    init = {"r0_factor": args.r0_factor, "q0_factor": args.q0_factor}
    print(f"{args.motion}, {args.duration:g} s, {args.twin} twin, FSMC, R0 = "
          f"{args.r0_factor:g} x true, Q0 = {args.q0_factor:g} x default_q(), seeds 0.."
          f"{args.seeds - 1}\n")
    print("| estimator | x RMSE mm | est. x RMSE um (worst) | est. v RMSE mm/s | NEES (4 dof) | "
          "NIS enc | NIS cam | NIS acc | stopped |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    band = None
    for est in args.estimators.split(","):
        rows = []
        stopped = 0
        for seed in range(args.seeds):
            try:
                r = simulate(prep.reference, cfg, controller="fsmc", estimator=est, seed=seed,
                             estimator_init=init, twin=args.twin)
            except ConfigError as exc:
                print(f"error: {exc}", file=sys.stderr)
                return 2
            m = {**tracking_metrics(r), **estimation_metrics(r)}
            if r.meta.get("safety_stop"):
                stopped += 1
                continue
            rows.append(m)
            if band is None and "nees_mean_lo95" in m and np.isfinite(m["nees_mean_lo95"]):
                band = (m["nees_mean_lo95"], m["nees_mean_hi95"],
                        m["nis_mean_lo95"][0], m["nis_mean_hi95"][0])

        def values(key: str, i: int | None = None, rows: list = rows) -> list[float]:
            v = [(r[key][i] if i is not None else r[key]) for r in rows if key in r]
            return [x for x in v if x is not None and np.isfinite(x)]

        def fmt(v: list[float], scale: float = 1.0, spec: str = ".3g") -> str:
            return format(scale * float(np.mean(v)), spec) if v else "-"

        ex = values("est_rmse_displacement_mm")
        worst = f" ({1e3 * max(ex):.3g})" if ex else ""
        print(f"| {est} | {fmt(values('rmse_displacement_mm'))} | "
              f"{fmt(ex, 1e3)}{worst} | {fmt(values('est_rmse_velocity_mm_s'))} | "
              f"{fmt(values('nees_mean'))} | {fmt(values('nis_mean', 0))} | "
              f"{fmt(values('nis_mean', 1))} | {fmt(values('nis_mean', 2))} | "
              f"{stopped}/{args.seeds} |")
    if band:
        print(f"\n95 % bands of one run's means: NEES [{band[0]:.2f}, {band[1]:.2f}], NIS of the "
              f"encoder [{band[2]:.3f}, {band[3]:.3f}] (camera and accelerometer: see a run's "
              "metrics.json)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
