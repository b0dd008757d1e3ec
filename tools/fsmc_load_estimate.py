"""FSMC on the realistic twin with and without the estimator's load-torque estimate fed
forward, over the nominal plant and three drawn plants, on a record outside the comparison.

    python tools/fsmc_load_estimate.py [--motion northridge-mul009] [--duration 30]

Prints the Markdown table of docs/model.md ("Why FSMC+AUKF loses the table").
"""

from __future__ import annotations

import argparse

from shaketable.output.summary import tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

PLANTS = (None, 1, 2, 3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="northridge-mul009")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    base = load_config()
    prep = prepare_reference(args.motion, base, duration_s=args.duration)
    print(f"{prep.motion}, {args.duration:g} s, scale {prep.scale_factor:.3g}, seed {args.seed}; "
          "x RMSE mm / a NRMSE %, (stopped) = limit switch\n")
    plants = " | ".join("nominal" if p is None else f"plant {p}" for p in PLANTS)
    print(f"| FSMC with | load estimate fed forward | {plants} |\n|---|---|"
          + "---:|" * len(PLANTS))
    for estimator in ("none", "ekf", "aukf"):
        for use in ((True, False) if estimator != "none" else (True,)):
            cells = []
            for plant in PLANTS:
                r = simulate(prep.reference, base, controller="fsmc", estimator=estimator,
                             seed=args.seed, plant_seed=plant,
                             load_feedback="filter" if use else "none")
                m = tracking_metrics(r)
                stop = " (stopped)" if r.meta["safety_stop"] else ""
                cells.append(f"{m['rmse_displacement_mm']:.3f} / "
                             f"{m['nrmse_acceleration_pct']:.0f}{stop}")
            fed = "-" if estimator == "none" else ("yes" if use else "no")
            print(f"| {estimator.upper()} | {fed} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
