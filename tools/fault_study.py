"""The fault study alone: each fault of the scenario's [fault_study] list x its configurations,
against the same run without the fault, on a record outside the paper's comparison.

    python tools/fault_study.py [--motion northridge-mul009] [--duration 30] [--twin realistic]
                                [--seed 0] [--q0-factor 1|tuned]

Prints the Markdown table of docs/estimation.md ("Sensor faults") and which configurations
survive which faults. `shaketable compare --faults` puts the same study in the comparison's
report, from the comparison's Q; this tool starts from a single run's (RUN_Q0_FACTOR) unless
told otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses

from shaketable.report.fault_table import fault_table, survival
from shaketable.sim.config import load_config
from shaketable.sim.runner import RUN_Q0_FACTOR
from shaketable.studies.fault_study import run_fault_study
from shaketable.studies.q_tuning import resolve_q0_factor
from shaketable.studies.scenarios import load_scenario


def main() -> None:
    spec = load_scenario().fault_study
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motion", default=spec.motion)
    ap.add_argument("--duration", type=float, default=spec.duration_s)
    ap.add_argument("--twin", default="realistic")
    ap.add_argument("--seed", type=int, default=spec.seed)
    ap.add_argument("--q0-factor", default=str(RUN_Q0_FACTOR),
                    help="Q's scale of default_q(), or 'tuned' ([q_tuning], compare's start)")
    args = ap.parse_args()
    q0 = resolve_q0_factor(args.q0_factor, "--q0-factor")
    spec = dataclasses.replace(spec, motion=args.motion, duration_s=args.duration,
                               seed=args.seed)
    study = run_fault_study(spec, load_config(), q0, args.twin)
    print(f"{study['motion']}, {spec.duration_s:g} s, {args.twin} twin, seed {spec.seed}, "
          f"Q = {q0:g} x default_q()\n")
    print(fault_table(study))
    print()
    print("\n".join(survival(study)))


if __name__ == "__main__":
    main()
