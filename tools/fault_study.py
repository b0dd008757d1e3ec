"""The fault study: each fault of a fixed list x the paper's configurations, against the same run
without the fault, on a record outside the paper's comparison.

    python tools/fault_study.py [--motion northridge-mul009] [--duration 30] [--twin realistic]

Prints the Markdown table of docs/estimation.md ("Sensor faults"): displacement RMSE with the
fault (and its ratio to the fault-free run), the estimate's displacement error, the time from the
fault's start to the isolation of its channel, and the safety stop if one ended the run.
"""

from __future__ import annotations

import argparse

from shaketable.experiment.config import load_config
from shaketable.experiment.q_tuning import resolve_q0_factor
from shaketable.experiment.reference import prepare_reference
from shaketable.experiment.runner import RUN_Q0_FACTOR, simulate
from shaketable.experiment.summary import estimation_metrics, fault_metrics, tracking_metrics
from shaketable.sensors.faults import parse_fault

FAULTS = (
    "dropout:camera@5+10",
    "freeze:linear_encoder@5",
    "bias:accelerometer@5+10=0.1g",
    "saturate:accelerometer@5=0.05g",
    "spikes:linear_encoder@5+10=5",
)
# The paper's five, and PID on the AUKF: a controller that does not feed back the load estimate.
CONFIGS = (("pid", "none"), ("fsmc", "ekf"), ("fsmc", "ukf"), ("fsmc", "aekf"), ("fsmc", "aukf"),
           ("pid", "aukf"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="northridge-mul009")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--twin", default="realistic")
    ap.add_argument("--seed", type=int, default=0)
    # the documented table's start is a run's (RUN_Q0_FACTOR); "tuned" is the comparison's
    ap.add_argument("--q0-factor", default=str(RUN_Q0_FACTOR),
                    help="Q's scale of default_q(), or 'tuned' ([q_tuning], compare's start)")
    args = ap.parse_args()
    q0 = resolve_q0_factor(args.q0_factor, "--q0-factor")
    cfg = load_config()
    prep = prepare_reference(args.motion, cfg, duration_s=args.duration)
    print(f"{prep.motion}, {args.duration:g} s, {args.twin} twin, seed {args.seed}, "
          f"Q = {q0:g} x default_q()\n")
    print("| fault | configuration | x RMSE mm (x fault-free) | estimate x RMSE mm | "
          "isolated after s | safety stop |\n|---|---|---:|---:|---:|---|")
    for controller, estimator in CONFIGS:
        kw = dict(controller=controller, estimator=estimator, twin=args.twin, seed=args.seed,
                  estimator_init={"q0_factor": q0})
        base = simulate(prep.reference, cfg, **kw)
        b = tracking_metrics(base)["rmse_displacement_mm"]
        name = f"{controller.upper()}+{estimator.upper()}"
        est = estimation_metrics(base).get("est_rmse_displacement_mm")
        print(f"| none | {name} | {b:.3f} | {'-' if est is None else f'{est:.3f}'} | - | "
              f"{'yes' if base.meta['safety_stop'] else 'no'} |", flush=True)
        for spec in FAULTS:
            r = simulate(prep.reference, cfg, faults=[parse_fault(spec)], **kw)
            m = tracking_metrics(r)["rmse_displacement_mm"]
            est = estimation_metrics(r).get("est_rmse_displacement_mm")
            (f,) = fault_metrics(r)["faults"]
            det = ("-" if estimator == "none" else "never" if f["detected_at_s"] is None
                   else f"{f['detected_at_s'] - f['start_s']:.3f}")
            stop = r.meta["safety_stop"]
            stop = "no" if not stop else stop.split(":")[0] + f" at {r.steps / 1000:.1f} s"
            print(f"| {spec} | {name} | {m:.3f} (x{m / b:.1f}) | "
                  f"{'-' if est is None else f'{est:.3f}'} | {det} | {stop} |", flush=True)


if __name__ == "__main__":
    main()
