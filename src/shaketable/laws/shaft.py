"""The motor shaft with the table reflected onto it (eq. 11's J; eq. 1's mechanical row).

    J dw/dt = T_e - beta w - T_load

T_e is the motor's torque (laws/pmsm.py: from the dq currents, or Kt times a measured q
current), beta the viscous damping, T_load everything else the shaft feels (friction, the
specimen, model error). The filters' two models (voltage and current input,
estimators/model.py) and the disturbance observer's load estimate call these, inlined.
"""

from __future__ import annotations

from numba import njit

__all__ = ["load_torque_n_m", "net_torque_n_m"]


@njit(cache=True, inline="always")
def net_torque_n_m(te: float, beta: float, w: float, t_load: float) -> float:
    """J dw/dt = T_e - beta w - T_load (the caller divides by its J, or scales by l / J)."""
    return te - beta * w - t_load


@njit(cache=True, inline="always")
def load_torque_n_m(te: float, beta: float, w: float, dw_dt: float, inertia: float) -> float:
    """The T_load that makes the law hold: T_e - beta w - J dw/dt."""
    return te - beta * w - inertia * dw_dt
