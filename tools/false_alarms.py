"""False alarms of the filters' channel fault detection on fault-free runs.

    python tools/false_alarms.py [--duration 30] [--estimators ekf,aukf]

Runs PID with each estimator on both twins and two records outside the paper's comparison
(Kobe Nishi-Akashi, Northridge Mulholland), and prints every isolation onset (a false alarm,
since no fault is injected) with the table's velocity at that instant, then the total.
"""

from __future__ import annotations

import argparse

import numpy as np

from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import RUN_Q0_FACTOR, simulate
from shaketable.studies.q_tuning import resolve_q0_factor

RECORDS = ("kobe", "northridge-mul009")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--estimators", default="ekf,aukf")
    # the documented table's start is a run's (RUN_Q0_FACTOR); "tuned" is the comparison's
    ap.add_argument("--q0-factor", default=str(RUN_Q0_FACTOR),
                    help="Q's scale of default_q(), or 'tuned' ([q_tuning], compare's start)")
    args = ap.parse_args()
    q0 = resolve_q0_factor(args.q0_factor, "--q0-factor")
    cfg = load_config()
    total, runs = 0, 0
    for motion in RECORDS:
        prep = prepare_reference(motion, cfg, duration_s=args.duration)
        for twin in ("ideal", "realistic"):
            for est in args.estimators.split(","):
                r = simulate(prep.reference, cfg, controller="pid", estimator=est, twin=twin,
                             estimator_init={"q0_factor": q0})
                runs += 1
                for ch in ("encoder", "camera", "accel"):
                    f = r["isolated_" + ch] > 0.5
                    onsets = np.flatnonzero(f & ~np.r_[False, f[:-1]])
                    total += onsets.size
                    for k in onsets:
                        print(f"{motion} {twin} {est} {ch}: isolated at {k * 1e-3:.3f} s, "
                              f"v = {r['v_m_s'][k] * 1e3:.1f} mm/s")
    print(f"{total} false alarms in {runs} fault-free runs of {args.duration:g} s "
          f"(each run watches 3 channels)")


if __name__ == "__main__":
    main()
