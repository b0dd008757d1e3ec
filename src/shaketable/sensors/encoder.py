"""Linear encoder on the table and incremental encoder on the motor shaft.

Both are ideal counters: the only imperfection is quantisation (the uniform rounding error has
variance resolution^2 / 12, which is the R an estimator should use for them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from shaketable.params import require_positive


@dataclass(frozen=True)
class LinearEncoderParams:
    resolution_m: float = 5e-6

    def __post_init__(self) -> None:
        require_positive("linear_encoder.resolution_m", self.resolution_m)

    @property
    def variance_m2(self) -> float:
        return self.resolution_m**2 / 12.0


@dataclass(frozen=True)
class ShaftEncoderParams:
    pulses_per_rev: int = 2500
    quadrature: int = 4

    def __post_init__(self) -> None:
        require_positive("shaft_encoder.pulses_per_rev", self.pulses_per_rev)
        if self.quadrature not in (1, 2, 4):
            from shaketable.errors import ConfigError

            raise ConfigError(
                f"shaft_encoder.quadrature = {self.quadrature!r}: expected 1, 2 or 4; fix the value"
            )

    @property
    def resolution_rad(self) -> float:
        return 2.0 * math.pi / (self.pulses_per_rev * self.quadrature)


@njit(cache=True)
def count(value: float, resolution: float) -> float:
    """The counter's whole count nearest ``value`` (what the rig sends, :func:`quantize`)."""
    return math.floor(value / resolution + 0.5)


@njit(cache=True)
def quantize(value: float, resolution: float) -> float:
    """The counter's reading: the nearest whole count.

    A counter truncates, but its zero is referenced to the middle of a count (the index pulse
    sets it there), so the reading error is uniform on [-res/2, res/2]: zero mean, variance
    res^2 / 12, the R the filters are told. A truncating reading would add a res/2 bias that
    no filter model expects (the adaptive filters then inflate R to res^2 / 3 to absorb it).
    """
    return count(value, resolution) * resolution
