"""The PID baseline's tuning procedure: a bandwidth sweep on records outside the comparison.

For each candidate bandwidth the PID (pole placement, nominal feedforward) plays three FEMA P695
records that the paper's comparison does not use, bare and with the structure, and the bandwidth
with the smallest worst-case sum of velocity and acceleration NRMSE is kept. Velocity is what
the FSMC tracks, acceleration is what the paper emphasises and what a higher bandwidth spoils
(the derivative term amplifies the encoders' quantisation); the worst case over records and
structure makes the choice robust rather than fitted. Run:

    python tools/tune_pid.py
"""

from __future__ import annotations

import dataclasses

import numpy as np

from shaketable.metrics.tracking import nrmse_pct
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

RECORDS = ("northridge-mul009", "imperial-valley-h-dlt262", "landers-yer270")
BANDWIDTHS_HZ = (3.0, 5.0, 8.0, 12.0, 16.0, 24.0)


def main() -> None:
    base = load_config()
    rows = []
    for f in BANDWIDTHS_HZ:
        cfg = dataclasses.replace(base, pid=dataclasses.replace(base.pid, bandwidth_hz=f))
        worst_v, worst_a = 0.0, 0.0
        for rec in RECORDS:
            for structure in (False, True):
                prep = prepare_reference(rec, cfg, structure=structure, duration_s=30.0)
                r = simulate(prep.reference, cfg, structure=structure, seed=0)
                if r.meta["safety_stop"]:
                    worst_v = worst_a = np.inf
                    continue
                worst_v = max(worst_v, nrmse_pct(r["v_m_s"], r["v_ref_m_s"]))
                worst_a = max(worst_a, nrmse_pct(r["a_m_s2"], r["a_ref_m_s2"]))
        rows.append((f, worst_v + worst_a))
        print(f"bandwidth {f:5.1f} Hz: worst velocity NRMSE {worst_v:6.3f} %, "
              f"worst acceleration NRMSE {worst_a:6.3f} %", flush=True)
    chosen = min(rows, key=lambda row: row[1])[0]
    print(f"chosen: {chosen:g} Hz (smallest worst-case velocity + acceleration NRMSE)")


if __name__ == "__main__":
    main()
