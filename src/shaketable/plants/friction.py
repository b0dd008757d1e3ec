"""Friction of the screw and the linear guides, at the table (not in the controller's model).

Coulomb friction is smoothed with tanh(v / v_s): the true sign() would make the ODE
discontinuous and RK4 would lose its order; with v_s = 1 mm/s the smoothed force reaches 76 % of
its full value at 1 mm/s, far below the 100 mm/s the table moves at.
"""

from __future__ import annotations

from dataclasses import dataclass

from shaketable.params import require_nonnegative, require_positive


@dataclass(frozen=True)
class FrictionParams:
    coulomb_n: float = 15.0
    viscous_n_s_m: float = 40.0
    smoothing_m_s: float = 1e-3

    def __post_init__(self) -> None:
        require_nonnegative("friction.coulomb_n", self.coulomb_n)
        require_nonnegative("friction.viscous_n_s_m", self.viscous_n_s_m)
        require_positive("friction.smoothing_m_s", self.smoothing_m_s)
