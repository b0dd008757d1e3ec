"""The servo drive: PI current loop at the drive's own rate, current and voltage limits.

The drive runs id* = 0, iq* = T*/Kt (limited to the drive's peak current) with a PI controller per
axis plus the usual dq decoupling (cross-coupling and back-EMF feed-forward), sampled at
``current_loop_hz`` with the voltage held between samples (a PWM-average model). The voltage
vector is limited to the bus, ``|v| <= V_bus / sqrt(3)`` (space-vector modulation), and the
integrators stop while it is limited (conditional integration, anti-windup).

PI tuning by pole-zero cancellation: kp = L w_c, ki = R w_c puts the current loop's closed-loop
pole at w_c = 2 pi f_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from shaketable.params import require_positive


@dataclass(frozen=True)
class DriveParams:
    bus_voltage_v: float = 310.0
    current_limit_a: float = 10.0
    current_loop_hz: float = 10000.0
    current_bandwidth_hz: float = 500.0

    def __post_init__(self) -> None:
        require_positive("drive.bus_voltage_v", self.bus_voltage_v)
        require_positive("drive.current_limit_a", self.current_limit_a)
        require_positive("drive.current_loop_hz", self.current_loop_hz)
        require_positive("drive.current_bandwidth_hz", self.current_bandwidth_hz)

    @property
    def voltage_limit_v(self) -> float:
        return self.bus_voltage_v / math.sqrt(3.0)


class CurrentLoop(NamedTuple):
    """The drive's current loop as it is set: the PI gains, the motor constants its decoupling
    assumes (the nameplate's on a real drive) and the voltage limit."""

    kp_d: float  # V/A
    ki_d: float  # V/(A s)
    kp_q: float
    ki_q: float
    ld_h: float
    lq_h: float
    pole_pairs: float
    flux_wb: float
    v_max: float  # V, the voltage vector's limit


@njit(cache=True)
def pi_current_step(iq_ref: float, i_d: float, i_q: float, w: float, integ: np.ndarray,
                    cl: CurrentLoop, dt: float) -> tuple[float, float]:
    """One sample of the dq PI current loop; returns (vd, vq). ``integ`` = [int_ed, int_eq]."""
    kp_d, ki_d, kp_q, ki_q, ld, lq, pole_pairs, flux, v_max = cl
    e_d = -i_d
    e_q = iq_ref - i_q
    pw = pole_pairs * w
    vd = kp_d * e_d + ki_d * integ[0] - pw * lq * i_q
    vq = kp_q * e_q + ki_q * integ[1] + pw * (ld * i_d + flux)
    mag = math.sqrt(vd * vd + vq * vq)
    if mag > v_max:
        scale = v_max / mag
        vd *= scale
        vq *= scale
    else:
        integ[0] += e_d * dt
        integ[1] += e_q * dt
    return vd, vq


@dataclass(frozen=True)
class DriveEffectsParams:
    """What the real drive has beyond the ideal current loop (the realistic twin).

    Phase-current sensing (two Hall sensors) with offsets left after the drive's auto-zero,
    white noise and a 12-bit ADC over +-15 A; the PWM applies the voltage computed at one
    sample during the next (one period of delay). The decoupling and the PI gains use the
    nameplate R, L and lambda, never the motor's true, warm values.
    """

    current_offset_a_a: float = 0.020
    current_offset_b_a: float = -0.015
    current_noise_a: float = 0.010
    current_adc_bits: int = 12
    current_range_a: float = 15.0
    pwm_delay_samples: int = 1

    def __post_init__(self) -> None:
        from shaketable.params import require_finite, require_nonnegative

        require_finite("drive_effects.current_offset_a_a", self.current_offset_a_a)
        require_finite("drive_effects.current_offset_b_a", self.current_offset_b_a)
        require_nonnegative("drive_effects.current_noise_a", self.current_noise_a)
        require_positive("drive_effects.current_adc_bits", self.current_adc_bits)
        require_positive("drive_effects.current_range_a", self.current_range_a)
        if self.pwm_delay_samples not in (0, 1):
            from shaketable.errors import ConfigError

            raise ConfigError(f"drive_effects.pwm_delay_samples = {self.pwm_delay_samples!r}: "
                              "expected 0 or 1; fix the value")

    @property
    def current_lsb_a(self) -> float:
        return 2.0 * self.current_range_a / 2**self.current_adc_bits
