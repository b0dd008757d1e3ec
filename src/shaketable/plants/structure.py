"""The test structure: an SDOF flexible specimen that pushes back on the table.

Relative coordinate u = x_mass - x_table. With table acceleration a:
    m u'' = -k u - c u' - m a          (the specimen, excited through its base)
    base shear on the table  F = k u + c u'
The paper's 11.9 kg structure (Table 5) has no stated frequency; 5 Hz and 2 % damping are typical
of a laboratory steel or aluminium frame of that mass and sit inside the earthquakes' band, which
makes the control-structure interaction real (docs/model.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shaketable.params import require_positive, require_range


@dataclass(frozen=True)
class StructureParams:
    mass_kg: float = 11.9
    frequency_hz: float = 5.0
    damping_ratio: float = 0.02

    def __post_init__(self) -> None:
        require_positive("structure.mass_kg", self.mass_kg)
        require_positive("structure.frequency_hz", self.frequency_hz)
        require_range("structure.damping_ratio", self.damping_ratio, 0.0, 2.0)

    @property
    def stiffness_n_m(self) -> float:
        return self.mass_kg * (2.0 * math.pi * self.frequency_hz) ** 2

    @property
    def damping_n_s_m(self) -> float:
        return 2.0 * self.damping_ratio * self.mass_kg * 2.0 * math.pi * self.frequency_hz
