"""The permanent-magnet synchronous motor in the rotor dq frame (paper eq. 1, signs corrected).

    Ld did/dt = vd - R id + p w Lq iq
    Lq diq/dt = vq - R iq - p w (Ld id + lam)
    Te        = 1.5 p (lam iq + (Ld - Lq) id iq),     Kt = 1.5 p lam

The paper's eq. (1) has sign slips (and Ld where Lq belongs in the back-EMF term); this is the
standard amplitude-invariant form (docs/estimation.md). The twin's motor (plants/) and the
filters' model (estimators/model.py) both call these, inlined (laws/rk4.py says why).
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

__all__ = ["DqMotor", "dq_current_jacobian", "dq_current_rates", "dq_torque",
           "dq_torque_gradient", "torque_constant_n_m_per_a"]


class DqMotor(NamedTuple):
    """The motor's constants in the equations above."""

    ld_h: float
    lq_h: float
    r_ohm: float
    flux_wb: float  # lam
    pole_pairs: float  # p


def torque_constant_n_m_per_a(pole_pairs: float, flux_wb: float) -> float:
    """Kt = 1.5 p lam (N m/A), the torque per q-axis ampere (exact for id = 0 or Ld = Lq)."""
    return 1.5 * pole_pairs * flux_wb


@njit(cache=True, inline="always")
def dq_current_rates(m: DqMotor, w: float, i_d: float, i_q: float, vd: float, vq: float,
                     coupling: float = 1.0) -> tuple[float, float]:
    """(did/dt, diq/dt) of the dq voltage equations above at shaft speed w (rad/s).

    ``coupling`` = 0 drops the p w L i cross terms (the estimators' linear validation model;
    the back-EMF p w lam stays); 1 is the machine."""
    ld, lq, r, flux = m.ld_h, m.lq_h, m.r_ohm, m.flux_wb
    pw = m.pole_pairs * w  # the electrical speed
    did = (vd - r * i_d + coupling * pw * lq * i_q) / ld
    diq = (vq - r * i_q - pw * (coupling * ld * i_d + flux)) / lq
    return did, diq


@njit(cache=True, inline="always")
def dq_current_jacobian(m: DqMotor, w: float, i_d: float, i_q: float, coupling: float = 1.0
                        ) -> tuple[float, float, float, float, float, float]:
    """The derivatives of :func:`dq_current_rates` by (id, iq, w): (d did / d id,
    d did / d iq, d did / d w, d diq / d id, d diq / d iq, d diq / d w)."""
    ld, lq, r, flux, pole_pairs = m
    return (-r / ld, coupling * pole_pairs * w * lq / ld, coupling * pole_pairs * lq * i_q / ld,
            -coupling * pole_pairs * w * ld / lq, -r / lq,
            -pole_pairs * (coupling * ld * i_d + flux) / lq)


@njit(cache=True, inline="always")
def dq_torque(pole_pairs: float, flux: float, ld: float, lq: float, i_d: float,
              i_q: float) -> float:
    """Te = 1.5 p (lam iq + (Ld - Lq) id iq)."""
    return 1.5 * pole_pairs * (flux * i_q + (ld - lq) * i_d * i_q)


@njit(cache=True, inline="always")
def dq_torque_gradient(pole_pairs: float, flux: float, ld: float, lq: float, i_d: float,
                       i_q: float) -> tuple[float, float]:
    """(dTe/did, dTe/diq) of :func:`dq_torque`."""
    return 1.5 * pole_pairs * (ld - lq) * i_q, 1.5 * pole_pairs * (flux + (ld - lq) * i_d)
