"""The realistic twin's effects one at a time: PID and FSMC+AUKF tracking on a record outside
the paper's comparison, each effect group alone on top of the compliant drivetrain, then all.

    python tools/effects_table.py [--motion northridge-mul009] [--duration 30] [--seed 0]

Prints the Markdown table of docs/model.md ("What each effect does to tracking").
"""

from __future__ import annotations

import argparse

from shaketable.output.summary import tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.effects import GROUPS, only
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

CONFIGS = (("pid", "none"), ("fsmc", "aukf"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default="northridge-mul009")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_config()
    prep = prepare_reference(args.motion, cfg, duration_s=args.duration)
    rows = [("ideal twin (rigid)", None), ("drivetrain only", [])]
    rows += [(f"drivetrain + {g}", [g]) for g in GROUPS]
    rows += [("all (the realistic twin)", list(GROUPS))]
    head = " | ".join(f"{c.upper()}+{e.upper()} x mm / a NRMSE %" for c, e in CONFIGS)
    print(f"{prep.motion}, {args.duration:g} s, scale {prep.scale_factor:.3g} "
          f"({prep.binding_limit}), seed {args.seed}\n")
    print(f"| twin | {head} |\n|---|" + "---:|" * len(CONFIGS))
    for label, groups in rows:
        cells = []
        for controller, estimator in CONFIGS:
            twin = "ideal" if groups is None else "realistic"
            c = cfg if groups is None else only(cfg, groups)
            r = simulate(prep.reference, c, controller=controller, estimator=estimator,
                         seed=args.seed, twin=twin)
            m = tracking_metrics(r)
            stop = " (stopped)" if r.meta["safety_stop"] else ""
            cells.append(f"{m['rmse_displacement_mm']:.3f} / {m['nrmse_acceleration_pct']:.1f}"
                         f"{stop}")
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
