"""The estimators' model of the table: nominal PMSM in dq, rigid screw and stage, RK4 at 1 ms.

States ``x = [id A, iq A, w rad/s, theta rad, T_load N m]``, inputs
``u = [vd_avg V, vq_avg V, iq_ref A]`` (the drive's average applied dq voltages over the last
control period; ``iq_ref`` is carried for users' models but this one does not need it).

Continuous dynamics (docs/estimation.md: the paper's eq. 1 with its sign slips corrected)::

    Ld did/dt = vd - R id + p w Lq iq
    Lq diq/dt = vq - R iq - p w (Ld id + lam)
    J  dw/dt  = Te - beta w - T_load,      Te = 1.5 p (lam iq + (Ld - Lq) id iq)
    dtheta/dt = w
    dT_load/dt = 0 + noise                 (random walk: friction, specimen push-back, model error)

with the reflected inertia ``J = j + M l^2 / xi`` (eq. 11), ``M = m + m1 + payload`` (eq. 8),
``l = h / (2 pi)``. Discretised with one classical RK4 step per control period, the input held
over the step (the paper's choice). Measurements (eq. 21)::

    y_encoder = l theta,   y_camera = l theta (at the frame's instant),   y_accel = l dw/dt
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from importlib import resources
from typing import Any

import numpy as np
from numba import njit

from shaketable.errors import ConfigError
from shaketable.estimators import layout as lo
from shaketable.params import require_positive
from shaketable.plants.pmsm import dq_current_rates, dq_torque

__all__ = [
    "EstimatorModelParams",
    "accel_m_s2",
    "deriv",
    "load_torque",
    "measure",
    "measure_jacobian",
    "rk4_step",
    "rk4_step_jacobian",
]


@dataclasses.dataclass(frozen=True)
class EstimatorModelParams:
    """Nominal parameters of the estimators' model (Table 3, SI units).

    ``rotor_inertia_kg_m2`` is Table 3's j read as 8.05512e-4 kg m^2 (docs/model.md); the
    reflected inertia :attr:`inertia_kg_m2` adds the moving mass through the screw (eq. 11).
    ``dq_cross_coupling=False`` drops the ``p w L i`` terms so that, with ``Ld = Lq``, the model
    is linear: only for validating the filters against a plain Kalman filter.
    """

    resistance_ohm: float = 0.9585
    ld_h: float = 0.00525
    lq_h: float = 0.00525
    pole_pairs: int = 8
    flux_wb: float = 0.1827
    rotor_inertia_kg_m2: float = 8.05512e-4
    viscous_n_m_s: float = 3.035e-4
    lead_m: float = 0.020
    screw_efficiency: float = 0.9
    moving_mass_kg: float = 26.75
    dt_s: float = 1e-3
    dq_cross_coupling: bool = True

    def __post_init__(self) -> None:
        for name in (
            "resistance_ohm",
            "ld_h",
            "lq_h",
            "flux_wb",
            "rotor_inertia_kg_m2",
            "lead_m",
            "screw_efficiency",
            "moving_mass_kg",
            "dt_s",
        ):
            require_positive(name, getattr(self, name))
        if self.viscous_n_m_s < 0 or not math.isfinite(self.viscous_n_m_s):
            raise ConfigError(
                f"viscous_n_m_s = {self.viscous_n_m_s!r}: expected a finite value >= 0; "
                "fix the value"
            )
        if isinstance(self.pole_pairs, bool) or not isinstance(self.pole_pairs, int):
            raise ConfigError(
                f"pole_pairs = {self.pole_pairs!r}: expected a positive integer; fix the value"
            )
        if self.pole_pairs < 1:
            raise ConfigError(
                f"pole_pairs = {self.pole_pairs!r}: expected a positive integer; fix the value"
            )
        if self.screw_efficiency > 1.0:
            raise ConfigError(
                f"screw_efficiency = {self.screw_efficiency!r}: expected a value in (0, 1]; "
                "fix the value"
            )
        if self.dt_s > 0.1:
            raise ConfigError(
                f"dt_s = {self.dt_s!r}: expected the control period (about 1e-3 s); fix the value"
            )

    @property
    def m_per_rad(self) -> float:
        """Table travel per shaft radian, l = h / (2 pi)."""
        return self.lead_m / (2.0 * math.pi)

    @property
    def inertia_kg_m2(self) -> float:
        """Reflected inertia on the motor shaft, J = j + M l^2 / xi (eq. 11)."""
        return self.rotor_inertia_kg_m2 + self.moving_mass_kg * self.m_per_rad**2 / (
            self.screw_efficiency
        )

    @property
    def torque_constant_n_m_per_a(self) -> float:
        """Kt = 1.5 p lam (for Ld = Lq, or id = 0)."""
        return 1.5 * self.pole_pairs * self.flux_wb

    @classmethod
    def from_table_toml(
        cls, table: Mapping[str, Any], dt_s: float = 1e-3, dq_cross_coupling: bool = True
    ) -> EstimatorModelParams:
        """Build from the table configuration (the [motor], [screw], [stage] sections).

        ``table`` is the parsed TOML (e.g. :func:`shaketable.params.read_toml` of
        ``data/table.toml``, possibly merged with a user's override). Other sections are
        ignored; a missing key in these three is an error naming it.
        """

        def get(section: str, key: str) -> Any:
            sec = table.get(section)
            if not isinstance(sec, Mapping) or key not in sec:
                raise ConfigError(
                    f"[{section}] {key} missing from the table configuration; "
                    "add it (see data/table.toml)"
                )
            return sec[key]

        motor = "motor"
        pole_pairs = get(motor, "pole_pairs")
        if isinstance(pole_pairs, float) and pole_pairs.is_integer():
            pole_pairs = int(pole_pairs)
        mass = (
            float(get("stage", "stage_mass_kg"))
            + float(get("stage", "carriage_mass_kg"))
            + float(table.get("stage", {}).get("payload_kg", 0.0))
        )
        return cls(
            resistance_ohm=float(get(motor, "resistance_ohm")),
            ld_h=float(get(motor, "ld_h")),
            lq_h=float(get(motor, "lq_h")),
            pole_pairs=pole_pairs,
            flux_wb=float(get(motor, "flux_wb")),
            rotor_inertia_kg_m2=float(get(motor, "rotor_inertia_kg_m2")),
            viscous_n_m_s=float(get(motor, "viscous_n_m_s")),
            lead_m=float(get("screw", "lead_m")),
            screw_efficiency=float(get("screw", "efficiency")),
            moving_mass_kg=mass,
            dt_s=dt_s,
            dq_cross_coupling=dq_cross_coupling,
        )

    @classmethod
    def default(cls) -> EstimatorModelParams:
        """From the packaged default table (``shaketable/data/table.toml``)."""
        return cls.from_table_toml(default_table())

    def to_array(self) -> np.ndarray:
        """The model part of the kernel parameter array ``p`` (other entries zero)."""
        p = np.zeros(lo.N_P)
        p[lo.P_R_OHM] = self.resistance_ohm
        p[lo.P_LD_H] = self.ld_h
        p[lo.P_LQ_H] = self.lq_h
        p[lo.P_POLES] = float(self.pole_pairs)
        p[lo.P_FLUX_WB] = self.flux_wb
        p[lo.P_J_KG_M2] = self.inertia_kg_m2
        p[lo.P_BETA_N_M_S] = self.viscous_n_m_s
        p[lo.P_L_M_PER_RAD] = self.m_per_rad
        p[lo.P_DT_S] = self.dt_s
        p[lo.P_COUPLING] = 1.0 if self.dq_cross_coupling else 0.0
        return p


def default_table() -> dict[str, Any]:
    """The packaged default table configuration as a dict."""
    import tomllib

    with resources.files("shaketable").joinpath("data/table.toml").open("rb") as fh:
        return tomllib.load(fh)


# ---- kernels ------------------------------------------------------------------------------------


@njit(cache=True)
def deriv(p: np.ndarray, x: np.ndarray, u: np.ndarray, dx: np.ndarray) -> None:
    """Continuous-time dx/dt of the model (docs/estimation.md, corrected eq. 1)."""
    R = p[lo.P_R_OHM]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    c = p[lo.P_COUPLING]
    i_d = x[0]
    i_q = x[1]
    w = x[2]
    dx[0], dx[1] = dq_current_rates(Ld, Lq, R, lam, pp * w, i_d, i_q, u[0], u[1], c)
    te = dq_torque(pp, lam, Ld, Lq, i_d, i_q)
    dx[2] = (te - p[lo.P_BETA_N_M_S] * w - x[4]) / p[lo.P_J_KG_M2]
    dx[3] = w
    dx[4] = 0.0


@njit(cache=True)
def load_torque(p: np.ndarray, te: float, w: float, dw_dt: float) -> float:
    """T_load that makes :func:`deriv`'s mechanical row hold: J dw/dt = Te - beta w - T_load
    (N m; the disturbance observer's law, observers/disturbance.py)."""
    return te - p[lo.P_BETA_N_M_S] * w - p[lo.P_J_KG_M2] * dw_dt


@njit(cache=True)
def deriv_jacobian(p: np.ndarray, x: np.ndarray, A: np.ndarray) -> None:
    """A = d(dx/dt)/dx of :func:`deriv` at x (5 x 5)."""
    R = p[lo.P_R_OHM]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    J = p[lo.P_J_KG_M2]
    c = p[lo.P_COUPLING]
    i_d = x[0]
    i_q = x[1]
    w = x[2]
    for i in range(5):
        for j in range(5):
            A[i, j] = 0.0
    A[0, 0] = -R / Ld
    A[0, 1] = c * pp * w * Lq / Ld
    A[0, 2] = c * pp * Lq * i_q / Ld
    A[1, 0] = -c * pp * w * Ld / Lq
    A[1, 1] = -R / Lq
    A[1, 2] = -pp * (c * Ld * i_d + lam) / Lq
    A[2, 0] = 1.5 * pp * (Ld - Lq) * i_q / J
    A[2, 1] = 1.5 * pp * (lam + (Ld - Lq) * i_d) / J
    A[2, 2] = -p[lo.P_BETA_N_M_S] / J
    A[2, 4] = -1.0 / J
    A[3, 2] = 1.0


@njit(cache=True)
def rk4_step(p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """One classical RK4 step of length dt with u held: out = f(x, u) (eq. 25's f)."""
    work = np.empty((5, 5))
    rk4_step_w(p, x, u, out, work)


@njit(cache=True)
def _rates(
    R: float, iLd: float, iLq: float, Ld: float, Lq: float, pp: float, lam: float, c: float,
    iJ: float, beta: float, i_d: float, i_q: float, w: float, tl: float, vd: float, vq: float,
) -> tuple[float, float, float]:
    """(did/dt, diq/dt, dw/dt) of :func:`deriv` in scalars (dtheta/dt = w, dT_load/dt = 0).

    The UKF's hot path: plants/pmsm.py's equations written out with the reciprocals of L and
    J, which the eleven sigma points reuse at every stage. Calling the shared functions would
    change the rounding, and the closed loop amplifies a last-bit change of the estimate
    into tens of um within a run (measured against tests/data/golden_loop_v1.npz)."""
    did = (vd - R * i_d + c * pp * w * Lq * i_q) * iLd
    diq = (vq - R * i_q - pp * w * (c * Ld * i_d + lam)) * iLq
    dw = (1.5 * pp * (lam * i_q + (Ld - Lq) * i_d * i_q) - beta * w - tl) * iJ
    return did, diq, dw


@njit(cache=True)
def rk4_step_w(
    p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray, work: np.ndarray
) -> None:
    """:func:`rk4_step` without allocation: the four stages in scalars (registers), the
    structure used (theta integrates w, T_load is constant over the step). ``work`` is
    unused (kept for a uniform signature)."""
    h = p[lo.P_DT_S]
    R = p[lo.P_R_OHM]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    c = p[lo.P_COUPLING]
    beta = p[lo.P_BETA_N_M_S]
    iLd = 1.0 / Ld
    iLq = 1.0 / Lq
    iJ = 1.0 / p[lo.P_J_KG_M2]
    vd = u[0]
    vq = u[1]
    i_d = x[0]
    i_q = x[1]
    w = x[2]
    tl = x[4]
    hh = 0.5 * h
    a1, b1, c1 = _rates(R, iLd, iLq, Ld, Lq, pp, lam, c, iJ, beta, i_d, i_q, w, tl, vd, vq)
    w2 = w + hh * c1
    a2, b2, c2 = _rates(
        R, iLd, iLq, Ld, Lq, pp, lam, c, iJ, beta, i_d + hh * a1, i_q + hh * b1, w2, tl, vd, vq
    )
    w3 = w + hh * c2
    a3, b3, c3 = _rates(
        R, iLd, iLq, Ld, Lq, pp, lam, c, iJ, beta, i_d + hh * a2, i_q + hh * b2, w3, tl, vd, vq
    )
    w4 = w + h * c3
    a4, b4, c4 = _rates(
        R, iLd, iLq, Ld, Lq, pp, lam, c, iJ, beta, i_d + h * a3, i_q + h * b3, w4, tl, vd, vq
    )
    h6 = h / 6.0
    out[0] = i_d + h6 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    out[1] = i_q + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
    out[2] = w + h6 * (c1 + 2.0 * c2 + 2.0 * c3 + c4)
    out[3] = x[3] + h6 * (w + 2.0 * w2 + 2.0 * w3 + w4)
    out[4] = tl


@njit(cache=True)
def rk4_step_jacobian(
    p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray, F: np.ndarray
) -> None:
    """RK4 step (as :func:`rk4_step`) and its exact Jacobian F = d out / d x (eq. 35).

    The Jacobian is propagated through the four stages (chain rule on the stage states:
    dk2/dx = A(x2) (I + h/2 dk1/dx), ...), so F is the derivative of the discrete map the
    filter actually uses, not of a continuous-time approximation.
    """
    h = p[lo.P_DT_S]
    work = np.empty((11, 5, 5))
    k1 = work[0, 0]
    k2 = work[0, 1]
    k3 = work[0, 2]
    k4 = work[0, 3]
    xs = work[0, 4]
    A = work[1]
    D1 = work[2]
    D2 = work[3]
    D3 = work[4]
    D4 = work[5]
    # stage 1
    deriv(p, x, u, k1)
    deriv_jacobian(p, x, D1)
    # stage 2: x2 = x + h/2 k1, dx2/dx = I + h/2 D1
    for i in range(5):
        xs[i] = x[i] + 0.5 * h * k1[i]
    deriv(p, xs, u, k2)
    deriv_jacobian(p, xs, A)
    _stage_jac(A, D1, 0.5 * h, D2)
    # stage 3
    for i in range(5):
        xs[i] = x[i] + 0.5 * h * k2[i]
    deriv(p, xs, u, k3)
    deriv_jacobian(p, xs, A)
    _stage_jac(A, D2, 0.5 * h, D3)
    # stage 4
    for i in range(5):
        xs[i] = x[i] + h * k3[i]
    deriv(p, xs, u, k4)
    deriv_jacobian(p, xs, A)
    _stage_jac(A, D3, h, D4)
    for i in range(5):
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for j in range(5):
            F[i, j] = h / 6.0 * (D1[i, j] + 2.0 * D2[i, j] + 2.0 * D3[i, j] + D4[i, j])
        F[i, i] += 1.0


@njit(cache=True)
def _stage_jac(A: np.ndarray, Dprev: np.ndarray, c: float, out: np.ndarray) -> None:
    """out = A (I + c Dprev)."""
    for i in range(5):
        for j in range(5):
            s = A[i, j]
            for t in range(5):
                s += c * A[i, t] * Dprev[t, j]
            out[i, j] = s


@njit(cache=True)
def accel_m_s2(p: np.ndarray, x: np.ndarray) -> float:
    """Table acceleration l dw/dt from the model at state x (independent of the input)."""
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    te = dq_torque(pp, lam, Ld, Lq, x[0], x[1])
    return p[lo.P_L_M_PER_RAD] * (te - p[lo.P_BETA_N_M_S] * x[2] - x[4]) / p[lo.P_J_KG_M2]


@njit(cache=True)
def measure(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """h(x) of eq. 21: [l theta, l theta, l dw/dt] (the camera's delay is handled outside),
    and l theta of the shaft encoder's standby where y has its entry (standby.py)."""
    lm = p[lo.P_L_M_PER_RAD]
    y[0] = lm * x[3]
    y[1] = lm * x[3]
    y[2] = accel_m_s2(p, x)
    if y.shape[0] > lo.CH_SHAFT:
        y[lo.CH_SHAFT] = y[0]


@njit(cache=True)
def measure_jacobian(p: np.ndarray, x: np.ndarray, H: np.ndarray) -> None:
    """H = dh/dx (3 x 5, eq. 36; 4 x 5 with the standby's row), analytic."""
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    lm = p[lo.P_L_M_PER_RAD]
    g = lm / p[lo.P_J_KG_M2]
    for i in range(H.shape[0]):
        for j in range(5):
            H[i, j] = 0.0
    H[0, 3] = lm
    H[1, 3] = lm
    if H.shape[0] > lo.CH_SHAFT:
        H[lo.CH_SHAFT, 3] = lm
    H[2, 0] = g * 1.5 * pp * (Ld - Lq) * x[1]
    H[2, 1] = g * 1.5 * pp * (lam + (Ld - Lq) * x[0])
    H[2, 2] = -g * p[lo.P_BETA_N_M_S]
    H[2, 4] = -g
