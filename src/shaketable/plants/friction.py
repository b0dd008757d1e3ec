"""Friction of the screw and the linear guides, at the table (not in the controller's model).

Coulomb friction is smoothed with tanh(v / v_s): the true sign() would make the ODE
discontinuous and RK4 would lose its order; with v_s = 1 mm/s the smoothed force reaches 76 % of
its full value at 1 mm/s, far below the 100 mm/s the table moves at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.laws.screw import travel_per_radian_m
from shaketable.params import require_nonnegative, require_positive

FloatOrArray = float | np.ndarray


@dataclass(frozen=True)
class FrictionParams:
    coulomb_n: float = 15.0
    viscous_n_s_m: float = 40.0
    smoothing_m_s: float = 1e-3

    def __post_init__(self) -> None:
        require_nonnegative("friction.coulomb_n", self.coulomb_n)
        require_nonnegative("friction.viscous_n_s_m", self.viscous_n_s_m)
        require_positive("friction.smoothing_m_s", self.smoothing_m_s)


@dataclass(frozen=True)
class StribeckParams:
    """Friction with stiction, a Stribeck dip and a viscous part (the realistic twin).

    ``F(v) = [F_c + (F_s - F_c) exp(-(v / v_s)^2)] tanh(v / v_eps) + sigma_2 v``: the static
    (breakaway) level F_s near rest, falling to the Coulomb level F_c above the Stribeck
    velocity v_s, plus viscous drag. ``v_eps`` regularises the sign at rest; it is chosen so
    that the map's slope at rest, F_s / v_eps, keeps the 10 kHz RK4 stable (checked by the
    twin, docs/model.md): a static map rather than LuGre's bristle state, whose stiffness would
    need far smaller steps for a presliding regime (a few um) at the encoder's 5 um resolution.
    Units follow the side it acts on: N and m/s at the stage, N m and rad/s on the screw.
    """

    coulomb: float
    static: float
    stribeck_velocity: float
    viscous: float
    regularisation_velocity: float

    def __post_init__(self) -> None:
        require_nonnegative("friction.coulomb", self.coulomb)
        require_nonnegative("friction.static", self.static)
        require_positive("friction.stribeck_velocity", self.stribeck_velocity)
        require_nonnegative("friction.viscous", self.viscous)
        require_positive("friction.regularisation_velocity", self.regularisation_velocity)


def friction_map(v: FloatOrArray, sgn: FloatOrArray, fc: float, fs: float, vs: float,
                 visc: float) -> FloatOrArray:
    """F(v) = [F_c + (F_s - F_c) exp(-(v / v_s)^2)] sgn + sigma_2 v, the friction law of the
    twin (both its rigid and its realistic plant), with the regularised sign ``sgn`` =
    tanh(v / v_eps) given (the screw's efficiency loss shares it). Without stiction (F_s = F_c)
    it is Coulomb + viscous, and the Stribeck term is not evaluated. Plain NumPy, so that the
    quasi-static inverse model applies it to whole records; compiled as :func:`stribeck_signed`.
    """
    level = fc
    if fs != fc:
        r = v / vs
        level = fc + (fs - fc) * np.exp(-r * r)
    return level * sgn + visc * v


stribeck_signed = njit(cache=True)(friction_map)


@njit(cache=True)
def stribeck_force(v: float, fc: float, fs: float, vs: float, visc: float, veps: float) -> float:
    """The friction law :func:`friction_map` at velocity v, its sign regularised at v_eps."""
    return stribeck_signed(v, math.tanh(v / veps), fc, fs, vs, visc)


@njit(cache=True)
def coulomb_viscous_force(v: float, fc: float, visc: float, veps: float) -> float:
    """The law without stiction (F_s = F_c): F_c tanh(v / v_eps) + sigma_2 v."""
    return stribeck_signed(v, math.tanh(v / veps), fc, fc, 1.0, visc)


@dataclass(frozen=True)
class GuideFrictionParams(StribeckParams):
    """The linear guides at the stage (N, m/s): four carriages, 0.0025 x the 26.75 kg moving
    mass's weight rolling plus about 1 N of seal drag each; static 1.75 x dynamic; Stribeck
    velocity 2 mm/s; the lubricant's viscous drag; the sign regularised at 0.05 mm/s."""

    coulomb: float = 4.7
    static: float = 8.2
    stribeck_velocity: float = 0.002
    viscous: float = 40.0
    regularisation_velocity: float = 5e-5


@dataclass(frozen=True)
class ScrewFrictionParams(StribeckParams):
    """The screw's preload drag and support bearings on the motor side (N m, rad/s): 0.075 N m
    (catalogues: a few hundredths of N m for a preloaded 20 mm nut), static 1.75 x; the same
    2 mm/s and 0.05 mm/s at the stage expressed as shaft speeds (/ l)."""

    coulomb: float = 0.075
    static: float = 0.13
    stribeck_velocity: float = 0.002 / travel_per_radian_m(0.020)
    viscous: float = 0.0
    regularisation_velocity: float = 5e-5 / travel_per_radian_m(0.020)
