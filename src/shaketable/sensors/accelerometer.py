"""ADXL203 MEMS accelerometer read through a 16-bit +-10 V DAQ.

Signal chain, each stage a physical one of the real part:
  sensing element (noise density, bias with random-walk drift, clipping at the +-1.7 g range)
  -> output RC low-pass (the datasheet's C_X/C_Y capacitor sets the bandwidth)
  -> cable to the DAQ, where the drive's PWM couples noise proportional to the motor current
  -> DAQ: sensitivity 1 V/g, +-10 V range, 16-bit quantisation.
The RC filter is integrated exactly at the plant's sub-step rate, with white noise of the
datasheet's density at that rate, so the sampled noise has the right spectrum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.params import require_nonnegative, require_positive, require_range
from shaketable.slots import Layout, Slot
from shaketable.units import G

ACCEL_PARAMS = Layout("A_", [
    Slot("A_RANGE", 1, "m/s^2", "the sensing element's range: it clips beyond"),
    Slot("A_ND", 1, "m/s^2/sqrt(Hz)", "noise density"),
    Slot("A_BW", 1, "Hz", "the output RC filter's bandwidth"),
    Slot("A_BIAS0", 1, "m/s^2", "initial bias"),
    Slot("A_WALK", 1, "m/s^2/sqrt(s)", "bias random walk"),
    Slot("A_EMI", 1, "m/s^2/A", "PWM noise on the cable per ampere of motor current"),
    Slot("A_LSB", 1, "m/s^2", "one DAQ code"),
    Slot("A_DAQMAX", 1, "m/s^2", "the DAQ's range"),
])
AP = ACCEL_PARAMS.index("AccelParams")


@dataclass(frozen=True)
class AccelerometerParams:
    range_g: float = 1.7
    noise_density_g_rt_hz: float = 110e-6
    bandwidth_hz: float = 50.0
    bias_g: float = 0.005
    bias_walk_g_rt_s: float = 2e-4
    emi_g_per_a: float = 0.002
    sensitivity_v_per_g: float = 1.0
    daq_range_v: float = 10.0
    daq_bits: int = 16
    # The realistic twin only: the part's sensitivity differs from the one the lab uses
    # (ADXL203: 960-1040 mV/g at 5 V, ratiometric with the supply), and the bracket it is
    # screwed to resonates (a second-order mount between stage and sensing element).
    scale_factor_error: float = 0.02
    mount_frequency_hz: float = 2000.0
    mount_damping_ratio: float = 0.05

    def __post_init__(self) -> None:
        require_range("accelerometer.scale_factor_error", self.scale_factor_error, -0.5, 0.5)
        require_positive("accelerometer.mount_frequency_hz", self.mount_frequency_hz)
        require_range("accelerometer.mount_damping_ratio", self.mount_damping_ratio, 1e-4, 2.0)
        require_positive("accelerometer.range_g", self.range_g)
        require_nonnegative("accelerometer.noise_density_g_rt_hz", self.noise_density_g_rt_hz)
        require_positive("accelerometer.bandwidth_hz", self.bandwidth_hz)
        require_nonnegative("accelerometer.bias_walk_g_rt_s", self.bias_walk_g_rt_s)
        require_nonnegative("accelerometer.emi_g_per_a", self.emi_g_per_a)
        require_positive("accelerometer.sensitivity_v_per_g", self.sensitivity_v_per_g)
        require_positive("accelerometer.daq_range_v", self.daq_range_v)
        require_positive("accelerometer.daq_bits", self.daq_bits)

    @property
    def lsb_m_s2(self) -> float:
        lsb_v = 2.0 * self.daq_range_v / 2**self.daq_bits
        return lsb_v / self.sensitivity_v_per_g * G

    def noise_variance_m2_s4(self, current_a: float = 0.0) -> float:
        """Variance of one sample's noise: filtered white noise (pi/2 f_c ENBW), EMI, LSB^2/12."""
        white = (self.noise_density_g_rt_hz * G) ** 2 * (math.pi / 2.0) * self.bandwidth_hz
        emi = (self.emi_g_per_a * G * current_a) ** 2
        return white + emi + self.lsb_m_s2**2 / 12.0

    def pack(self) -> np.ndarray:
        """The kernels' parameter array (:data:`ACCEL_PARAMS`), SI units."""
        ap = ACCEL_PARAMS.zeros()
        ap[AP.RANGE] = self.range_g * G
        ap[AP.ND] = self.noise_density_g_rt_hz * G
        ap[AP.BW] = self.bandwidth_hz
        ap[AP.BIAS0] = self.bias_g * G
        ap[AP.WALK] = self.bias_walk_g_rt_s * G
        ap[AP.EMI] = self.emi_g_per_a * G
        ap[AP.LSB] = self.lsb_m_s2
        ap[AP.DAQMAX] = self.daq_range_v / self.sensitivity_v_per_g * G
        return ap


@njit(cache=True)
def rc_filter_substep(ap: np.ndarray, y: float, a_true: float, bias: float, z: float,
                      h: float) -> float:
    """One exact sub-step of the output RC filter; the element clips before the filter."""
    a_in = a_true + bias
    lim = ap[AP.RANGE]
    if a_in > lim:
        a_in = lim
    elif a_in < -lim:
        a_in = -lim
    # White noise of density ND sampled at 1/h has standard deviation ND sqrt(1 / (2 h)).
    a_in += ap[AP.ND] * math.sqrt(0.5 / h) * z
    alpha = 1.0 - math.exp(-2.0 * math.pi * ap[AP.BW] * h)
    return y + alpha * (a_in - y)


@njit(cache=True)
def daq_code(ap: np.ndarray, y_filtered: float, current_a: float, z_emi: float) -> float:
    """The DAQ's integer code for the filtered output, with current-proportional EMI.

    One code is ``ap[AP.LSB]`` m/s^2 (the rig's handshake states the scale).
    """
    v = y_filtered + ap[AP.EMI] * abs(current_a) * z_emi
    vmax = ap[AP.DAQMAX]
    if v > vmax:
        v = vmax
    elif v < -vmax:
        v = -vmax
    return math.floor(v / ap[AP.LSB] + 0.5)


@njit(cache=True)
def daq_sample(ap: np.ndarray, y_filtered: float, current_a: float, z_emi: float) -> float:
    """The DAQ's reading in m/s^2 (:func:`daq_code` times the LSB)."""
    return daq_code(ap, y_filtered, current_a, z_emi) * ap[AP.LSB]
