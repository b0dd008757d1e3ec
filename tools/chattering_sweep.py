"""Chattering of SMC against FSMC as the boundary layer narrows (docs/control.md).

Table 2's phi = 0.01 m/s is wide enough that the SMC never leaves its layer on the scaled
records, so there is no chattering for the fuzzy system to remove. This sweep narrows phi (and
the FSMC's input scale with it, s_scale = 1.75 phi, which keeps the two controllers' small-signal
gains equal) and reports both controllers' command over 10-15 s of Kobe. Run:

    python tools/chattering_sweep.py [../shared/motions/RSN1106_KOBE_KJM000.AT2]
"""

from __future__ import annotations

import dataclasses
import sys

from shaketable.output.summary import command_metrics, tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate

PHIS_M_S = (0.01, 0.005, 0.002, 0.001)


def main() -> None:
    motion = sys.argv[1] if len(sys.argv) > 1 else "kobe"
    base = load_config()
    prep = prepare_reference(motion, base, duration_s=30.0)
    # the paper's premise, the comparison's start when docs/control.md's sweep was measured
    # (the comparison now starts from the tuned Q, data/scenario.toml [q_tuning])
    init = {"r0_factor": 10.0, "q0_factor": 0.1}
    print("phi m/s | controller | RMS 10-15 s N m | RMS > 25 Hz N m | accel RMSE m/s^2")
    for phi in PHIS_M_S:
        cfg = dataclasses.replace(
            base, smc=dataclasses.replace(base.smc, boundary_layer_m_s=phi),
            fsmc=dataclasses.replace(base.fsmc, s_scale_m_s=1.75 * phi))
        for ctrl in ("smc", "fsmc"):
            r = simulate(prep.reference, cfg, controller=ctrl, estimator="aukf",
                         estimator_init=init)
            c, t = command_metrics(r), tracking_metrics(r)
            print(f"{phi:7.3f} | {ctrl:10s} | {c['chattering_rms_10_15s']:15.4f} | "
                  f"{c['chattering_hf_rms_10_15s']:15.4f} | {t['rmse_acceleration_m_s2']:.4f}",
                  flush=True)


if __name__ == "__main__":
    main()
