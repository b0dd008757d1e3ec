"""The estimators' model of the table: nominal PMSM in dq, rigid screw and stage, RK4 at 1 ms.

States ``x = [id A, iq A, w rad/s, theta rad, T_load N m]``, inputs
``u = [vd_avg V, vq_avg V, iq_meas A]`` (the drive's average applied dq voltages over the last
control period and its measured q current). The voltage model (``[model] input = "voltage"``)
takes the voltages; the current model (``"current"``, for drives that report no voltages)
holds id = 0 and iq = iq_meas over the step, so only its mechanical rows move::

    J dw/dt = Kt iq_meas - beta w - T_load,   dtheta/dt = w,   T_load a random walk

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
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from shaketable.errors import ConfigError
from shaketable.estimators import layout as lo
from shaketable.laws.pmsm import (
    DqMotor,
    dq_current_jacobian,
    dq_current_rates,
    dq_torque,
    dq_torque_gradient,
    torque_constant_n_m_per_a,
)
from shaketable.laws.rk4 import declare, rk4, rk4_tangent
from shaketable.laws.screw import reflected_inertia_kg_m2, travel_per_radian_m
from shaketable.laws.shaft import load_torque_n_m, net_torque_n_m
from shaketable.params import require_positive
from shaketable.plants.pmsm import MotorParams
from shaketable.plants.table import ScrewParams, StageParams

__all__ = [
    "MODEL_INPUTS",
    "EstimatorModelParams",
    "accel_m_s2",
    "deriv",
    "hold_currents",
    "load_torque",
    "measure",
    "measure_jacobian",
    "rk4_step",
    "rk4_step_jacobian",
]


# What drives the filters' model: the applied dq voltages, or the measured q current.
MODEL_INPUTS = ("voltage", "current")


@dataclasses.dataclass(frozen=True)
class EstimatorModelParams:
    """Nominal parameters of the estimators' model (Table 3, SI units).

    ``rotor_inertia_kg_m2`` is Table 3's j read as 8.05512e-4 kg m^2 (docs/model.md); the
    reflected inertia :attr:`inertia_kg_m2` adds the moving mass through the screw (eq. 11).
    ``input`` is what drives the model: ``"voltage"``, the drive's average applied dq voltages
    (id, iq are states), or ``"current"``, the drive's measured q current (id, iq held at 0 and
    iq_meas with variance ``current_sd_a`` squared; docs/estimation.md, "Current as input").
    ``dq_cross_coupling=False`` drops the ``p w L i`` terms so that, with ``Ld = Lq``, the model
    is linear: only for validating the filters against a plain Kalman filter.
    """

    resistance_ohm: float = MotorParams.resistance_ohm
    ld_h: float = MotorParams.ld_h
    lq_h: float = MotorParams.lq_h
    pole_pairs: int = MotorParams.pole_pairs
    flux_wb: float = MotorParams.flux_wb
    rotor_inertia_kg_m2: float = MotorParams.rotor_inertia_kg_m2
    viscous_n_m_s: float = MotorParams.viscous_n_m_s
    lead_m: float = ScrewParams.lead_m
    screw_efficiency: float = ScrewParams.efficiency
    moving_mass_kg: float = StageParams().moving_mass_kg
    dt_s: float = 1e-3
    dq_cross_coupling: bool = True
    input: str = "voltage"
    current_sd_a: float = 0.010

    def __post_init__(self) -> None:
        if self.input not in MODEL_INPUTS:
            raise ConfigError(
                f"[model] input = {self.input!r}: expected one of {', '.join(MODEL_INPUTS)}; "
                "fix the value (\"current\" for a drive that reports no voltages)"
            )
        require_positive("current_sd_a", self.current_sd_a)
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
        return travel_per_radian_m(self.lead_m)

    @property
    def inertia_kg_m2(self) -> float:
        """Reflected inertia on the motor shaft, J = j + M l^2 / xi (eq. 11)."""
        return reflected_inertia_kg_m2(self.rotor_inertia_kg_m2, self.moving_mass_kg,
                                       self.m_per_rad, self.screw_efficiency)

    @property
    def torque_constant_n_m_per_a(self) -> float:
        """Kt = 1.5 p lam (for Ld = Lq, or id = 0)."""
        return torque_constant_n_m_per_a(self.pole_pairs, self.flux_wb)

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
        p[lo.P_INPUT_CURRENT] = 1.0 if self.input == "current" else 0.0
        p[lo.P_CURRENT_VAR_A2] = self.current_sd_a**2
        return p


def default_table() -> dict[str, Any]:
    """The packaged default table configuration as a dict."""
    import tomllib

    with resources.files("shaketable").joinpath("data/table.toml").open("rb") as fh:
        return tomllib.load(fh)


# ---- kernels ------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def model_motor(p: np.ndarray) -> DqMotor:
    """The filters' motor, as their parameters hold it."""
    return DqMotor(p[lo.P_LD_H], p[lo.P_LQ_H], p[lo.P_R_OHM], p[lo.P_FLUX_WB], p[lo.P_POLES])


@njit(cache=True, inline="always")
def deriv(p: np.ndarray, x: np.ndarray, u: np.ndarray, dx: np.ndarray) -> None:
    """Continuous-time dx/dt of the model (docs/estimation.md, corrected eq. 1).

    With the current as input (``P_INPUT_CURRENT``) id and iq are held over the step at the
    values :func:`hold_currents` set, so Te = Kt iq_meas drives the mechanical row."""
    i_d = x[lo.X_ID]
    i_q = x[lo.X_IQ]
    w = x[lo.X_W]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    if p[lo.P_INPUT_CURRENT] != 0.0:
        dx[lo.X_ID] = 0.0
        dx[lo.X_IQ] = 0.0
    else:
        dx[lo.X_ID], dx[lo.X_IQ] = dq_current_rates(model_motor(p), w, i_d, i_q, u[lo.U_VD],
                                                    u[lo.U_VQ], p[lo.P_COUPLING])
    te = dq_torque(pp, lam, Ld, Lq, i_d, i_q)
    dx[lo.X_W] = net_torque_n_m(te, p[lo.P_BETA_N_M_S], w, x[lo.X_T_LOAD]) / p[lo.P_J_KG_M2]
    dx[lo.X_THETA] = w
    dx[lo.X_T_LOAD] = 0.0


@njit(cache=True)
def hold_currents(p: np.ndarray, x: np.ndarray, P: np.ndarray, u: np.ndarray) -> None:
    """With the current as input: id = 0 (the drive's id*), iq = the measured q current
    ``u[U_IQ_MEAS]``, each uncorrelated with the rest and as uncertain as the current
    sensing, so the filter's prediction carries the current's noise into w. No-op for the
    voltage model."""
    if p[lo.P_INPUT_CURRENT] == 0.0:
        return
    x[lo.X_ID] = 0.0
    x[lo.X_IQ] = u[lo.U_IQ_MEAS]
    var = p[lo.P_CURRENT_VAR_A2]
    for i in (lo.X_ID, lo.X_IQ):
        for j in range(lo.N_X):
            P[i, j] = 0.0
            P[j, i] = 0.0
        P[i, i] = var


@njit(cache=True)
def load_torque(p: np.ndarray, te: float, w: float, dw_dt: float) -> float:
    """T_load that makes :func:`deriv`'s mechanical row hold: J dw/dt = Te - beta w - T_load
    (N m; the disturbance observer's law, observers/disturbance.py)."""
    return load_torque_n_m(te, p[lo.P_BETA_N_M_S], w, dw_dt, p[lo.P_J_KG_M2])


@njit(cache=True, inline="always")
def deriv_jacobian(p: np.ndarray, x: np.ndarray, A: np.ndarray) -> None:
    """A = d(dx/dt)/dx of :func:`deriv` at x (5 x 5)."""
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    J = p[lo.P_J_KG_M2]
    for i in range(lo.N_X):
        for j in range(lo.N_X):
            A[i, j] = 0.0
    i_d, i_q, w = lo.X_ID, lo.X_IQ, lo.X_W
    if p[lo.P_INPUT_CURRENT] == 0.0:
        A[i_d, i_d], A[i_d, i_q], A[i_d, w], A[i_q, i_d], A[i_q, i_q], A[i_q, w] = \
            dq_current_jacobian(model_motor(p), x[w], x[i_d], x[i_q], p[lo.P_COUPLING])
    dte_did, dte_diq = dq_torque_gradient(pp, lam, Ld, Lq, x[i_d], x[i_q])
    A[w, i_d] = dte_did / J
    A[w, i_q] = dte_diq / J
    A[w, w] = -p[lo.P_BETA_N_M_S] / J
    A[w, lo.X_T_LOAD] = -1.0 / J
    A[lo.X_THETA, w] = 1.0


class FilterModel(NamedTuple):
    """The filters' model as an RK4 model (laws/rk4.py): ``p`` and the held input ``u``."""

    p: np.ndarray
    u: np.ndarray


@njit(cache=True, inline="always")
def _filter_rates(model: FilterModel, x: np.ndarray, dx: np.ndarray) -> None:
    deriv(model.p, x, model.u, dx)


@njit(cache=True, inline="always")
def _filter_jacobian(model: FilterModel, x: np.ndarray, a: np.ndarray) -> None:
    deriv_jacobian(model.p, x, a)


declare(FilterModel, _filter_rates, _filter_jacobian)


@njit(cache=True)
def rk4_step(p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray) -> None:
    """One classical RK4 step of length dt with u held: out = f(x, u) (eq. 25's f)."""
    work = np.empty((5, 5))
    rk4_step_w(p, x, u, out, work)


@njit(cache=True)
def rk4_step_w(
    p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray, work: np.ndarray
) -> None:
    """:func:`rk4_step` without allocation: ``work`` is (5, 5) scratch."""
    rk4(FilterModel(p, u), x, p[lo.P_DT_S], work, out)


@njit(cache=True)
def rk4_step_jacobian(
    p: np.ndarray, x: np.ndarray, u: np.ndarray, out: np.ndarray, F: np.ndarray
) -> None:
    """RK4 step (as :func:`rk4_step`) and its exact Jacobian F = d out / d x (eq. 35), the
    derivative of the discrete map the filter uses (laws/rk4.py's ``rk4_tangent``)."""
    rk4_tangent(FilterModel(p, u), x, p[lo.P_DT_S], np.empty((6, 5, 5)), out, F)


@njit(cache=True)
def accel_m_s2(p: np.ndarray, x: np.ndarray) -> float:
    """Table acceleration l dw/dt from the model at state x (independent of the input)."""
    Ld = p[lo.P_LD_H]
    Lq = p[lo.P_LQ_H]
    pp = p[lo.P_POLES]
    lam = p[lo.P_FLUX_WB]
    te = dq_torque(pp, lam, Ld, Lq, x[lo.X_ID], x[lo.X_IQ])
    return (p[lo.P_L_M_PER_RAD]
            * net_torque_n_m(te, p[lo.P_BETA_N_M_S], x[lo.X_W], x[lo.X_T_LOAD])
            / p[lo.P_J_KG_M2])


@njit(cache=True)
def measure(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
    """h(x) of eq. 21: [l theta, l theta, l dw/dt] (the camera's delay is handled outside),
    and l theta of the shaft encoder's standby where y has its entry (standby.py)."""
    lm = p[lo.P_L_M_PER_RAD]
    y[lo.CH_ENCODER] = lm * x[lo.X_THETA]
    y[lo.CH_CAMERA] = lm * x[lo.X_THETA]
    y[lo.CH_ACCEL] = accel_m_s2(p, x)
    if y.shape[0] > lo.CH_SHAFT:
        y[lo.CH_SHAFT] = y[lo.CH_ENCODER]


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
        for j in range(lo.N_X):
            H[i, j] = 0.0
    H[lo.CH_ENCODER, lo.X_THETA] = lm
    H[lo.CH_CAMERA, lo.X_THETA] = lm
    if H.shape[0] > lo.CH_SHAFT:
        H[lo.CH_SHAFT, lo.X_THETA] = lm
    dte_did, dte_diq = dq_torque_gradient(pp, lam, Ld, Lq, x[lo.X_ID], x[lo.X_IQ])
    H[lo.CH_ACCEL, lo.X_ID] = g * dte_did
    H[lo.CH_ACCEL, lo.X_IQ] = g * dte_diq
    H[lo.CH_ACCEL, lo.X_W] = -g * p[lo.P_BETA_N_M_S]
    H[lo.CH_ACCEL, lo.X_T_LOAD] = -g
