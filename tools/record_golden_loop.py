"""Record golden runs of the pre-split loop (run once, before the split)."""
import numpy as np

from shaketable.experiment.config import load_config
from shaketable.experiment.reference import prepare_reference
from shaketable.experiment.runner import simulate

cfg = load_config()
cases = [("pid", "none", False, 0), ("fsmc", "aukf", True, 3), ("smc", "ekf", False, 1)]
out = {}
for ctrl, est, struct, seed in cases:
    prep = prepare_reference("kobe", cfg, structure=struct, duration_s=4.0, start_s=8.0)
    r = simulate(prep.reference, cfg, controller=ctrl, estimator=est, structure=struct, seed=seed)
    key = f"{ctrl}_{est}_{int(struct)}_{seed}"
    for name in ("x_m", "v_m_s", "iq_a", "torque_cmd_n_m", "acc_meas_m_s2",
                 "cam_x_m", "x_hat_m", "v_hat_m_s", "r_acc"):
        out[f"{key}/{name}"] = r[name]
    out[f"{key}/ref"] = np.vstack([prep.reference.x_m, prep.reference.v_m_s, prep.reference.a_m_s2])
np.savez_compressed("tests/data/golden_loop_v1.npz", **out)
