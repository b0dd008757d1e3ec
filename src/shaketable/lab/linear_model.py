"""The linearised twin's closed-loop response from drive (reference) to achieved motion.

Derivation (docs/workflow.md, "What identify measures"). The twin's loop is a sampled-data
system: at t_k the controller reads the sensors and sets T*_k, held over [t_k, t_k+1] (the
drive's PI current loop, tuned by pole-zero cancellation, is the first-order lag
``T_a' = (T* - T_a) / tau``, tau = 1 / (2 pi f_c)). Linearised continuous plant, shaft
coordinates, structure optional (plants/table.py's equations without their nonlinear parts):

    J w'   = T_a - b w + (l / xi) (k u + c u')          b = beta + (c_v + c_eq) l^2 / xi
    u''    = -(k u + c u') / m - l w'                    (the SDOF specimen, when mounted)
    a_f'   = (l w' - a_f) / tau_acc                      (the accelerometer's RC filter)

with outputs x = l theta, a = l w'. Coulomb friction F_c tanh(v / v_s) is replaced by its
Gaussian statistical linearisation c_eq = F_c sqrt(2 / pi) / sigma_v (Roberts and Spanos,
Random Vibration and Statistical Linearization, ch. 6) for a drive of velocity RMS sigma_v, or
left out. The plant is discretised with a zero-order hold (exact for the held command), giving
P_x(z), P_a(z), P_af(z).

The controller's law is linear in the reference and the feedback. For a consistent reference
(V_r = j w X_r, A_r = -w^2 X_r, how the drive is built) it is ``T = N(w) X_r - D_x(z) X -
D_a(z) A_f``, so ``X = P_x N X_r / (1 + P_x D_x + P_af D_a)`` and

    H_xx = X / X_r = P_x N / (1 + L),    H_aa = A / A_r = P_a N / ((1 + L) (-w^2))

PID (controllers/pid.py): N = (beta_hat j w - J_hat w^2) / l + Kp + Ki dt / (1 - z^-1)
+ Kd j w, D_x = Kp + Ki dt / (1 - z^-1) + Kd F_v(z), with the raw velocity feedback's
backward difference and 80 Hz filter F_v(z) = alpha (1 - z^-1) / (dt (1 - (1 - alpha) z^-1)).
TVC (controllers/tvc.py): N = l [(M_hat + k_a)(-w^2) + (c_hat + k_v) j w + k_x + I(z) k_i],
D_x = l [k_x + k_v F_v + k_i I(z)], D_a = l k_a F_a(z) with the controller's own filter.
The sensor noise, encoder quantisation and the limits are not in the model: the test compares
it with the identification where the coherence is high.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import cont2discrete

CONTROL_DT_S = 1e-3


def plant_matrices(cfg, structure: bool = False, velocity_rms_m_s: float | None = None,
                   inertia_kg_m2: float | None = None):
    """Continuous (A, B, C) of the linearised plant; outputs [x, a, a_filtered]."""
    table = cfg.table
    l = table.screw_m_per_rad
    xi = cfg.screw.efficiency
    j = table.reflected_inertia_kg_m2 if inertia_kg_m2 is None else inertia_kg_m2
    c_lin = cfg.friction.viscous_n_s_m
    if velocity_rms_m_s:
        c_lin += cfg.friction.coulomb_n * math.sqrt(2.0 / math.pi) / velocity_rms_m_s
    b = cfg.motor.viscous_n_m_s + c_lin * l * l / xi
    tau = 1.0 / (2.0 * math.pi * cfg.drive.current_bandwidth_hz)
    tau_acc = 1.0 / (2.0 * math.pi * cfg.accelerometer.bandwidth_hz)
    st = cfg.structure
    k_s, c_s, m_s = (st.stiffness_n_m, st.damping_n_s_m, st.mass_kg) if structure else (0, 0, 1)
    # states [theta, w, T_a, u, u', a_f]; wdot = r . state
    r = np.array([0.0, -b, 1.0, (l / xi) * k_s, (l / xi) * c_s, 0.0]) / j
    A = np.zeros((6, 6))
    A[0, 1] = 1.0
    A[1] = r
    A[2, 2] = -1.0 / tau
    A[3, 4] = 1.0
    A[4] = -l * r
    A[4, 3] -= k_s / m_s
    A[4, 4] -= c_s / m_s
    A[5] = l * r / tau_acc
    A[5, 5] -= 1.0 / tau_acc
    B = np.zeros((6, 1))
    B[2, 0] = 1.0 / tau
    C = np.zeros((3, 6))
    C[0, 0] = l
    C[1] = l * r
    C[2, 5] = 1.0
    if not structure:  # keep the unused structure states out (they would be uncontrollable)
        keep = [0, 1, 2, 5]
        A, B, C = A[np.ix_(keep, keep)], B[keep], C[:, keep]
    return A, B, C


def discrete_plant_response(cfg, f_hz: np.ndarray, dt_s: float = CONTROL_DT_S, **kw
                            ) -> np.ndarray:
    """P(z) at z = exp(j 2 pi f dt) for the outputs [x, a, a_f], shape (3, len(f))."""
    A, B, C = plant_matrices(cfg, **kw)
    Ad, Bd, Cd, _, _ = cont2discrete((A, B, C, np.zeros((3, 1))), dt_s, method="zoh")
    z = np.exp(2j * math.pi * np.asarray(f_hz) * dt_s)
    n = Ad.shape[0]
    out = np.full((3, z.size), np.nan, dtype=complex)
    for i, zi in enumerate(z):
        if f_hz[i] <= 0.0:
            continue  # z = 1 is the position integrator's pole: no finite response at DC
        out[:, i] = (Cd @ np.linalg.solve(zi * np.eye(n) - Ad, Bd))[:, 0]
    return out


def closed_loop_response(controller: str, cfg, f_hz: np.ndarray, *, structure: bool = False,
                         velocity_rms_m_s: float | None = None,
                         inertia_kg_m2: float | None = None, dt_s: float = CONTROL_DT_S
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(H_xx, H_aa): drive-to-achieved displacement and acceleration of the linearised twin.

    ``controller`` is "pid" or "tvc" (raw-sensor feedback, no estimator), with the
    configuration's gains. ``inertia_kg_m2`` replaces the twin's true reflected inertia.
    """
    f = np.asarray(f_hz, dtype=float)
    w = 2.0 * math.pi * f
    jw = 1j * w
    zinv = np.exp(-1j * w * dt_s)
    P = discrete_plant_response(cfg, f, dt_s, structure=structure,
                                velocity_rms_m_s=velocity_rms_m_s, inertia_kg_m2=inertia_kg_m2)
    px, pa, paf = P
    alpha_v = 1.0 - math.exp(-2.0 * math.pi * cfg.feedback.velocity_filter_hz * dt_s)
    f_v = alpha_v * (1.0 - zinv) / (dt_s * (1.0 - (1.0 - alpha_v) * zinv))
    with np.errstate(divide="ignore", invalid="ignore"):
        integ = np.where(f > 0, dt_s / np.where(f > 0, 1.0 - zinv, 1.0), np.nan)
    if controller == "pid":
        p = cfg.pid
        kp, ki, kd = p.gains()
        l = p.screw_m_per_rad
        ff = (p.viscous_n_m_s * jw - p.inertia_kg_m2 * w**2) / l if p.feedforward else 0.0
        N = ff + kp + ki * integ + kd * jw
        D_x = kp + ki * integ + kd * f_v
        D_a = 0.0
    elif controller == "tvc":
        p = cfg.tvc
        kx, kv, ka, ki = p.gains()
        l = p.screw_m_per_rad
        m_hat, c_hat = p.nominal_mass_kg, p.viscous_n_m_s / l**2
        ff = (m_hat * -(w**2) + c_hat * jw) if p.feedforward else 0.0
        N = l * (ff + ka * -(w**2) + kv * jw + kx + ki * integ)
        D_x = l * (kx + kv * f_v + ki * integ)
        alpha_a = p.accel_filter_alpha(dt_s)
        D_a = l * ka * alpha_a / (1.0 - (1.0 - alpha_a) * zinv)
    else:
        raise ValueError(f"no linear model of controller {controller!r}; pid or tvc")
    loop = 1.0 + px * D_x + paf * D_a
    with np.errstate(divide="ignore", invalid="ignore"):
        h_xx = px * N / loop
        h_aa = np.where(w > 0, pa * N / (loop * -(w**2)), np.nan)
    return h_xx, h_aa
