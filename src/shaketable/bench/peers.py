"""The libraries people would use instead, set up on the project's own model.

FilterPy (``UnscentedKalmanFilter``, ``ExtendedKalmanFilter``) with the estimators' RK4 model,
Q and R, as ``benchmarks/bench_estimators.py`` sets them up (factored here because that script
is not part of the package): the process and measurement models are the project's compiled
functions called from Python, which favours FilterPy (its model is not Python arithmetic).
scikit-fuzzy's ``ControlSystemSimulation`` with Table 1's rule base on the same universes and
terms as ``tests/controllers/test_fuzzy.py`` (the controllers' owner's reference set-up).

Everything here is optional: :func:`missing` names what is not installed.
"""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from shaketable.controllers.fuzzy import DEFAULT_RESOLUTION, RULES, TERMS

PEAKS = (-1.0, -0.5, 0.0, 0.5, 1.0)


def missing() -> list[str]:
    """Distribution names of the peers that cannot be imported (empty when all are there)."""
    out = []
    for mod, dist in (("filterpy.kalman", "filterpy"), ("skfuzzy.control", "scikit-fuzzy"),
                      ("networkx", "networkx")):
        try:  # import, not just find: a broken install must count as missing, not crash later
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                importlib.import_module(mod)
        except Exception:
            out.append(dist)
    return out


def skfuzzy_simulation(resolution: int = DEFAULT_RESOLUTION) -> Any:
    """Table 1's Mamdani system in scikit-fuzzy (min/min/max, centroid), no result cache."""
    import skfuzzy
    from skfuzzy import control as ctrl

    u = np.linspace(-1.0, 1.0, resolution)
    ev = ctrl.Antecedent(u, "ev")
    ea = ctrl.Antecedent(u, "ea")
    out = ctrl.Consequent(u, "u", defuzzify_method="centroid")
    for var in (ev, ea, out):
        for c, name in zip(PEAKS, TERMS, strict=True):
            var[name] = skfuzzy.trimf(u, [max(c - 0.5, -1.0), c, min(c + 0.5, 1.0)])
    rules = [
        ctrl.Rule(ev[TERMS[i]] & ea[TERMS[j]], out[TERMS[int(RULES[i, j])]])
        for i in range(5) for j in range(5)
    ]
    # cache=False: the inputs below never repeat, and a cache would only add hashing cost.
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def skfuzzy_step(sim: Any) -> Callable[[float, float], float]:
    """One scalar inference, as a controller calls it every period."""

    def one(x_v: float, x_a: float) -> float:
        sim.input["ev"] = x_v
        sim.input["ea"] = x_a
        sim.compute()
        return float(sim.output["u"])

    return one


class _Model:
    """The estimators' RK4 process model and measurement model, called from Python."""

    def __init__(self, p: np.ndarray) -> None:
        from shaketable.estimators.model import (
            measure,
            measure_jacobian,
            rk4_step,
            rk4_step_jacobian,
        )

        self.p = p
        self.u = np.zeros(3)
        self._rk4, self._rk4j = rk4_step, rk4_step_jacobian
        self._h, self._hj = measure, measure_jacobian

    def fx(self, x: np.ndarray, dt: float) -> np.ndarray:
        out = np.empty(5)
        self._rk4(self.p, np.ascontiguousarray(x, dtype=float).reshape(-1), self.u, out)
        return out

    def hx(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(3)
        self._h(self.p, np.ascontiguousarray(x, dtype=float).reshape(-1), out)
        return out

    def hjac(self, x: np.ndarray) -> np.ndarray:
        H = np.empty((3, 5))
        self._hj(self.p, np.ascontiguousarray(x, dtype=float).reshape(-1), H)
        return H


def filterpy_ukf_step(est: Any) -> Callable[[np.ndarray], np.ndarray]:
    """FilterPy UKF (Merwe sigma points alpha=1, beta=2, kappa=0 as ours) on ``est``'s model.

    The returned function takes one recorded input row (u at 3:6, y at 6:9, all channels
    present) and does predict + update; it returns the state estimate.
    """
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    m = _Model(est.p)
    f = UnscentedKalmanFilter(5, 3, est.model.dt_s, m.hx, m.fx,
                              MerweScaledSigmaPoints(5, 1.0, 2.0, 0.0))
    f.x, f.P, f.Q, f.R = est.x.copy(), est.P.copy(), np.diag(est.Q), np.diag(est.R)

    def one(row: np.ndarray) -> np.ndarray:
        m.u[:] = row[3:6]
        f.predict()
        f.update(row[6:9])
        return f.x

    one.model = m  # type: ignore[attr-defined]
    return one


def filterpy_ekf_step(est: Any) -> Callable[[np.ndarray], np.ndarray]:
    """FilterPy EKF: our RK4 prediction and its Jacobian (FilterPy's predict is linear), then
    FilterPy's ``update`` with our measurement Jacobian, as bench_estimators.py does."""
    from filterpy.kalman import ExtendedKalmanFilter

    m = _Model(est.p)
    f = ExtendedKalmanFilter(5, 3)
    f.x, f.P, f.Q, f.R = est.x.copy()[:, None], est.P.copy(), np.diag(est.Q), np.diag(est.R)
    F = np.empty((5, 5))
    out = np.empty(5)

    def hx_col(x: np.ndarray) -> np.ndarray:
        return m.hx(x)[:, None]

    def one(row: np.ndarray) -> np.ndarray:
        m.u[:] = row[3:6]
        m._rk4j(m.p, f.x.reshape(-1).copy(), m.u, out, F)
        f.F = F
        f.x = out.copy()[:, None]  # the nonlinear state prediction
        f.P = F @ f.P @ F.T + f.Q
        f.update(row[6:9, None], m.hjac, hx_col)
        return f.x

    return one


def peer_control_step(est: Any, fsmc: Any) -> Callable[[np.ndarray], float]:
    """FilterPy UKF + scikit-fuzzy FSMC: the whole control step a peer implementation makes.

    ``fsmc`` is the FSMCParams; the sliding variable and its derivative come from the UKF's
    estimate exactly as in :func:`shaketable.controllers.fsmc.fsmc_step` (less the s_dot
    low-pass, a few floating-point operations).
    """
    ukf = filterpy_ukf_step(est)
    m = ukf.model  # type: ignore[attr-defined]
    fuzzy = skfuzzy_step(skfuzzy_simulation(fsmc.resolution))
    l = fsmc.screw_m_per_rad
    peak = fuzzy(1.0, 1.0)
    alpha = fsmc.alpha_per_s

    def one(row: np.ndarray) -> float:
        xh = ukf(row)
        yh = m.hx(xh)
        x, v, a = l * xh[3], l * xh[2], yh[2]
        sv = (row[1] - v) + alpha * (row[0] - x)
        sd = (row[2] - a) + alpha * (row[1] - v)
        u_sw = fsmc.switching_gain_n_m * fuzzy(
            min(max(sv / fsmc.s_scale_m_s, -1.0), 1.0),
            min(max(sd / fsmc.sdot_scale_m_s2, -1.0), 1.0)) / peak
        u_eq = (fsmc.inertia_kg_m2 * (row[2] + alpha * (row[1] - v)) / l
                + fsmc.viscous_n_m_s * v / l + xh[4])
        return u_eq + u_sw

    return one
