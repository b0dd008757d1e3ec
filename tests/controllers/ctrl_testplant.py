"""A small, independent test plant for the controller tests (not the lead's twin).

Rigid shaft + ball screw + stage (``J w' = T - beta w - T_fric - T_load``), optional Coulomb and
viscous guide friction, optional SDOF structure on the table pushing back through its base
shear, torque limit, a first-order current-loop lag, RK4 with 10 sub-steps per 1 ms period.
Feedback: exact states, or a 5 um quantised encoder with filtered differentiation for velocity
and an accelerometer with white noise plus current-proportional EMI.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step

LEAD_M = 0.020
L_M_PER_RAD = LEAD_M / (2.0 * math.pi)
J_HAT = 9.0596e-4
BETA_HAT = 3.035e-4
J_TRUE = 8.05512e-4 + 26.75 * L_M_PER_RAD**2 / 0.9  # eq. (11), about 1.107e-3 kg m^2
KT_N_M_PER_A = 1.5 * 8 * 0.1827
TORQUE_LIMIT = KT_N_M_PER_A * 10.0
G = 9.80665

# plant parameter vector layout
P_J, P_BETA, P_FC, P_CV, P_MS, P_FS, P_ZS, P_TLIM, P_TAU = range(9)


def plant_params(
    j: float = J_HAT, beta: float = BETA_HAT, coulomb_n: float = 0.0, viscous_n_s_m: float = 0.0,
    struct_kg: float = 0.0, struct_hz: float = 5.0, struct_zeta: float = 0.02,
    current_lag_s: float = 0.0, torque_limit: float = TORQUE_LIMIT,
) -> np.ndarray:
    return np.array([j, beta, coulomb_n, viscous_n_s_m, struct_kg, struct_hz, struct_zeta,
                     torque_limit, current_lag_s], dtype=np.float64)


@njit(cache=True)
def _deriv(pp: np.ndarray, y: np.ndarray, t_cmd: float, out: np.ndarray) -> None:
    # y = [theta, w, z (structure drift, m), zd, T_applied]
    l = L_M_PER_RAD
    v = l * y[1]
    f_fric = pp[P_FC] * math.tanh(v / 1e-3) + pp[P_CV] * v
    f_struct = 0.0
    ms = pp[P_MS]
    if ms > 0.0:
        wn = 2.0 * math.pi * pp[P_FS]
        f_struct = ms * (wn * wn * y[2] + 2.0 * pp[P_ZS] * wn * y[3])  # base shear on table
    t_app = y[4] if pp[P_TAU] > 0.0 else t_cmd
    wd = (t_app - pp[P_BETA] * y[1] - (f_fric - f_struct) * l / 0.9) / pp[P_J]
    out[0] = y[1]
    out[1] = wd
    out[2] = y[3]
    if ms > 0.0:
        out[3] = -l * wd - f_struct / ms
    else:
        out[3] = 0.0
    out[4] = (t_cmd - y[4]) / pp[P_TAU] if pp[P_TAU] > 0.0 else 0.0


def simulate(kind: int, p: np.ndarray, s: np.ndarray, ref: np.ndarray, pp: np.ndarray,
             noisy: bool, noise: np.ndarray, vel_filter_hz: float, accel_noise: float,
             emi_per_a: float, use_load: bool, x0_offset_m: float = 0.0,
             v0_offset_m_s: float = 0.0):
    """Closed loop at 1 ms. ref is (N, 3). Returns x, v, a (true), u (commanded), and s[0]
    (the sliding variable the SMC / FSMC kernels keep) after each step.

    Every argument is cast to one type (``s``, the controller's state updated in place, is
    the factory's float64 array), so the kernel has one signature: tests/prewarm.py compiles
    it before the workers start, and no two workers write its cache at once."""
    f64 = np.float64
    return _closed_loop(int(kind), np.asarray(p, f64), s,
                        np.ascontiguousarray(ref, f64), np.asarray(pp, f64), bool(noisy),
                        np.asarray(noise, f64), float(vel_filter_hz), float(accel_noise),
                        float(emi_per_a), bool(use_load), float(x0_offset_m),
                        float(v0_offset_m_s))


@njit(cache=True)
def _closed_loop(kind, p, s, ref, pp, noisy, noise, vel_filter_hz, accel_noise, emi_per_a,
                 use_load, x0_offset_m, v0_offset_m_s):
    n = ref.shape[0]
    dt = 1e-3
    sub = 10
    h = dt / sub
    l = L_M_PER_RAD
    y = np.zeros(5)
    y[1] = (ref[0, 1] + v0_offset_m_s) / l
    y[0] = (ref[0, 0] + x0_offset_m) / l
    k1 = np.zeros(5)
    k2 = np.zeros(5)
    k3 = np.zeros(5)
    k4 = np.zeros(5)
    tmp = np.zeros(5)
    xs = np.zeros(n)
    vs = np.zeros(n)
    as_ = np.zeros(n)
    us = np.zeros(n)
    ss = np.zeros(n)
    fb = np.zeros(5)
    x_prev = l * y[0]
    v_filt = l * y[1]
    g = 1.0 - math.exp(-2.0 * math.pi * vel_filter_hz * dt) if vel_filter_hz > 0 else 1.0
    a_true = 0.0
    u = 0.0
    for kstep in range(n):
        x = l * y[0]
        v = l * y[1]
        _deriv(pp, y, u, tmp)
        a_true = l * tmp[1]
        if noisy:
            xq = 5e-6 * math.floor(x / 5e-6 + 0.5)
            v_raw = (xq - x_prev) / dt if kstep > 0 else v
            x_prev = xq
            v_filt += g * (v_raw - v_filt)
            cur = abs(u) / KT_N_M_PER_A
            fb[0] = xq
            fb[1] = v_filt
            fb[2] = a_true + (accel_noise + emi_per_a * cur) * noise[kstep]
        else:
            fb[0] = x
            fb[1] = v
            fb[2] = a_true
        if use_load:
            # ideal load estimate: everything the nominal model lacks, as shaft torque
            fb[3] = u - BETA_HAT * y[1] - J_HAT * tmp[1]
            fb[4] = 1.0
        else:
            fb[3] = 0.0
            fb[4] = 0.0
        u = control_step(kind, p, s, ref[kstep], fb, dt)
        if u > pp[P_TLIM]:
            u = pp[P_TLIM]
        elif u < -pp[P_TLIM]:
            u = -pp[P_TLIM]
        xs[kstep] = x
        vs[kstep] = v
        as_[kstep] = a_true
        us[kstep] = u
        ss[kstep] = s[0]  # the controller's own sliding variable (SMC / FSMC state)
        for _ in range(sub):
            _deriv(pp, y, u, k1)
            for i in range(5):
                tmp[i] = y[i] + 0.5 * h * k1[i]
            _deriv(pp, tmp, u, k2)
            for i in range(5):
                tmp[i] = y[i] + 0.5 * h * k2[i]
            _deriv(pp, tmp, u, k3)
            for i in range(5):
                tmp[i] = y[i] + h * k3[i]
            _deriv(pp, tmp, u, k4)
            for i in range(5):
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return xs, vs, as_, us, ss


def sine_reference(duration_s: float = 6.0, freq_hz: float = 2.0, v_peak: float = 0.1,
                   ramp_s: float = 0.5) -> np.ndarray:
    """x = A sin(2 pi f t) with a smooth (raised-cosine) amplitude ramp; columns x, v, a."""
    t = np.arange(0.0, duration_s, 1e-3)
    w = 2.0 * math.pi * freq_hz
    amp = v_peak / w
    env = np.where(t < ramp_s, 0.5 - 0.5 * np.cos(np.pi * np.minimum(t / ramp_s, 1.0)), 1.0)
    x = amp * env * np.sin(w * t)
    return _derivs(x)


def quake_reference(duration_s: float = 20.0, seed: int = 1, v_peak: float = 0.1,
                    x_peak: float = 0.072) -> np.ndarray:
    """Earthquake-like: band-limited (0.3-8 Hz) random displacement with a build-up / strong /
    decay envelope, scaled so that peak |v| <= v_peak and peak |x| <= x_peak; columns x, v, a."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1e-3)
    freqs = np.geomspace(0.3, 8.0, 40)
    x = np.zeros_like(t)
    for f in freqs:
        x += np.sin(2 * np.pi * f * t + rng.uniform(0, 2 * np.pi)) / f  # velocity ~ flat
    env = np.clip(t / 2.0, 0, 1) ** 2 * np.exp(-np.maximum(t - 8.0, 0.0) / 4.0)
    env *= np.clip((duration_s - t) / 1.0, 0, 1) ** 2  # come to rest
    x *= env
    r = _derivs(x)
    scale = min(v_peak / np.max(np.abs(r[:, 1])), x_peak / np.max(np.abs(r[:, 0])))
    return r * scale


def _derivs(x: np.ndarray) -> np.ndarray:
    v = np.gradient(x, 1e-3)
    a = np.gradient(v, 1e-3)
    return np.ascontiguousarray(np.column_stack([x, v, a]))
