"""Fault detection and isolation per measurement channel, inside the filters.

Two tests on each channel's samples, against the filter's own prediction:

- **Consistency**: the sum of the last W normalised innovations e^2 / S (S the predicted
  innovation variance, eq. 30 / Pyy) is chi-square with W degrees of freedom while the channel
  behaves as its model says. It is declared failed above the (1 - p_fa) quantile *and* when the
  window's mean e^2 exceeds ``min_nis_ratio`` (100: ten times the usual innovation) times the
  channel's baseline, a slow average of its e^2 while healthy (``baseline_s``). The baseline is
  what a real table needs: the model leaves out the accelerometer's output filter and a
  compliant drivetrain, so in strong motion a healthy channel's innovations run well above
  their predicted variance, and an adaptive filter moves that variance itself (R is adapted);
  a fault is a gross *change* of the innovations against their own history. A noise level that
  changes by less than the ratio is not a fault but what the adaptive filters are for (the
  paper's premise). This catches bias steps, drifts, gross extra noise, spikes and saturation.
- **Stuck value**: a frozen channel repeats its last value exactly. Identical samples alone are
  normal at rest (an encoder standing on a count), so the channel is declared frozen only when
  they repeat for N samples while the filter predicts the quantity moved by more than a margin.

A failed channel is isolated: it is neither fused nor seen by the adaptation of R and Q, so an
adaptive filter never learns a fault into R. The samples it gave before the alarm have pulled
the state (a frozen 5 um encoder makes the filter infer a large load torque within
milliseconds), so at isolation the filter's covariance is inflated by its initial P0, and the
remaining channels pull the state back. One channel at a time (the single-fault hypothesis):
while one is isolated, the others are not isolated on their innovations, since a model thrown
off by the first fault makes every channel look inconsistent and isolating them all would leave
the filter blind; a frozen channel, told by its own repeated samples, still is. Its
innovations are still watched against the
prediction, and it is taken back once it has been consistent with the prediction (the
chi-square test alone, against S, which has grown while the channel was out, relaxed tenfold
since the estimate without the channel is biased by what remains) and not stuck for a set time.
With no alarm the tests only observe: a fault-free run is the same with detection on or off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from shaketable.errors import ConfigError
from shaketable.estimators import layout as lo
from shaketable.params import require_positive, require_range

CHANNELS = ("encoder", "camera", "accel")
RECOVERY_RELAX = 10.0


@dataclass(frozen=True)
class FaultDetectionParams:
    """Windows and stuck counts in each channel's own samples (1 kHz, 30 /s, 1 kHz)."""

    enabled: bool = True
    false_alarm_probability: float = 1e-6  # per window, of the chi-square test
    min_nis_ratio: float = 100.0  # and a window mean e^2 above this x the channel's usual
    window_encoder: int = 50
    window_camera: int = 6
    window_accel: int = 50
    stuck_samples_encoder: int = 5
    stuck_samples_camera: int = 3
    stuck_samples_accel: int = 20
    stuck_motion_encoder_m: float = 25e-6  # five counts of the 5 um encoder
    stuck_motion_camera_m: float = 1e-3
    stuck_motion_accel_m_s2: float = 0.05
    recover_s: float = 0.5
    baseline_s: float = 2.0
    # The shaft encoder stands in for an isolated or missing linear encoder (standby.py); its
    # error as a stage position from the screw's catalogue class (docs/estimation.md).
    shaft_standby: bool = True
    shaft_position_sd_m: float = 10e-6
    # The encoder pair (standby.py): ten times the budget above; the camera referees when it
    # sides with one encoder by three times its 0.1 mm noise.
    pair_threshold_m: float = 100e-6
    pair_margin_m: float = 300e-6
    pair_samples: int = 5

    def __post_init__(self) -> None:
        require_range("fault_detection.false_alarm_probability", self.false_alarm_probability,
                      1e-15, 0.5)
        for name in ("window_encoder", "window_camera", "window_accel", "stuck_samples_encoder",
                     "stuck_samples_camera", "stuck_samples_accel", "pair_samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= lo.FD_WMAX:
                raise ConfigError(f"fault_detection.{name} = {v!r}: expected a whole number in "
                                  f"[1, {lo.FD_WMAX}]; fix the value")
        require_positive("fault_detection.min_nis_ratio", self.min_nis_ratio)
        for name in ("stuck_motion_encoder_m", "stuck_motion_camera_m",
                     "stuck_motion_accel_m_s2", "recover_s", "baseline_s",
                     "shaft_position_sd_m", "pair_threshold_m", "pair_margin_m"):
            require_positive(f"fault_detection.{name}", getattr(self, name))

    def thresholds(self) -> np.ndarray:
        """Each channel's chi-square (1 - p_fa) quantile of its window's sum of e^2 / S."""
        from shaketable.metrics.chi_square import chi2_isf

        wins = (self.window_encoder, self.window_camera, self.window_accel)
        return np.array([chi2_isf(self.false_alarm_probability, w) for w in wins])

    def fill(self, p: np.ndarray, rates_hz: tuple[float, float, float],
             p0_diag: np.ndarray | None = None,
             shaft_m_per_count: float | None = None) -> None:
        """Write the detector's entries of the estimator's parameter array ``p``; the shaft
        encoder's standby is on where its resolution at the table is given."""
        p[lo.P_FD_ON] = 1.0 if self.enabled else 0.0
        p[lo.P_FD_WIN:lo.P_FD_WIN + 3] = (self.window_encoder, self.window_camera,
                                         self.window_accel)
        p[lo.P_FD_THR:lo.P_FD_THR + 3] = self.thresholds()
        p[lo.P_FD_STUCK_N:lo.P_FD_STUCK_N + 3] = (
            self.stuck_samples_encoder, self.stuck_samples_camera, self.stuck_samples_accel)
        p[lo.P_FD_STUCK_MOVE:lo.P_FD_STUCK_MOVE + 3] = (
            self.stuck_motion_encoder_m, self.stuck_motion_camera_m,
            self.stuck_motion_accel_m_s2)
        p[lo.P_FD_RECOVER_N:lo.P_FD_RECOVER_N + 3] = [
            max(1, math.ceil(self.recover_s * r)) for r in rates_hz]
        p[lo.P_FD_BASE_ALPHA:lo.P_FD_BASE_ALPHA + 3] = [
            1.0 - math.exp(-1.0 / (self.baseline_s * r)) for r in rates_hz]
        p[lo.P_FD_RATIO] = self.min_nis_ratio
        if p0_diag is not None:
            p[lo.P_FD_INFLATE:lo.P_FD_INFLATE + lo.N_X] = p0_diag
        on = self.shaft_standby and shaft_m_per_count is not None
        p[lo.P_SB_ON] = 1.0 if on else 0.0
        if on:
            require_positive("shaft encoder resolution at the table (m)", shaft_m_per_count)
            p[lo.P_SB_R] = self.shaft_position_sd_m ** 2 + shaft_m_per_count ** 2 / 12.0
        p[lo.P_PAIR_THR] = self.pair_threshold_m
        p[lo.P_PAIR_MARGIN] = self.pair_margin_m
        p[lo.P_PAIR_N] = self.pair_samples


def reset_detector(aux: np.ndarray) -> None:
    """A fresh detector: every channel healthy, its baseline at the nominal e^2 / S = 1, and
    the encoder pair's referee without a camera innovation yet (standby.py)."""
    aux[lo.A_FD:lo.A_FD_WIN] = 0.0
    aux[lo.A_FD_LASTY:lo.A_FD_LASTY + 3] = np.nan
    aux[lo.A_PAIR_ECAM_K] = -1e12


@njit(cache=True)
def _reset_window(aux: np.ndarray, c: int) -> None:
    aux[lo.A_FD_SUM + c] = 0.0
    aux[lo.A_FD_E2SUM + c] = 0.0
    aux[lo.A_FD_COUNT + c] = 0.0
    aux[lo.A_FD_HEAD + c] = 0.0


@njit(cache=True)
def observe_channel(p: np.ndarray, aux: np.ndarray, c: int, e: float, S: float, y: float,
                    yref: float) -> bool:
    """Update channel c's tests with a sample (its innovation e and predicted variance S, its
    value, the prediction it was compared with); True while the channel is isolated."""
    if p[lo.P_FD_ON] == 0.0:
        return False
    nis = e * e / S
    e2 = e * e
    if not math.isfinite(nis):
        nis = 1e12
        e2 = 1e12
    w = int(p[lo.P_FD_WIN + c])
    base = lo.A_FD_WIN + c * lo.FD_WMAX
    base2 = lo.A_FD_E2WIN + c * lo.FD_WMAX
    head = int(aux[lo.A_FD_HEAD + c])
    count = int(aux[lo.A_FD_COUNT + c])
    s = aux[lo.A_FD_SUM + c]
    s2 = aux[lo.A_FD_E2SUM + c]
    if count >= w:
        s -= aux[base + head]
        s2 -= aux[base2 + head]
    else:
        count += 1
    aux[base + head] = nis
    aux[base2 + head] = e2
    s += nis
    s2 += e2
    aux[lo.A_FD_SUM + c] = s
    aux[lo.A_FD_E2SUM + c] = s2
    aux[lo.A_FD_COUNT + c] = count
    aux[lo.A_FD_HEAD + c] = (head + 1) % w
    # The usual e^2: an exponential average corrected for its start (so the first samples, taken
    # while the filter converges from P0, weigh no more than later ones), never below S. Without
    # the floor, an encoder standing on a count that the filter predicts exactly gives e = 0
    # sample after sample: the average, capped at a hundred times itself, would stay at 0, and
    # the ratio test would never fire for the rest of the run.
    weight = aux[lo.A_FD_BASEW + c]
    usual = max(aux[lo.A_FD_BASE + c] / weight, S) if weight > 0.0 else S
    ratio = s2 / (count * usual) if usual > 0.0 else 0.0
    aux[lo.A_FD_RATIO + c] = ratio
    inconsistent = (count >= w and s > p[lo.P_FD_THR + c] and ratio > p[lo.P_FD_RATIO])
    if y == aux[lo.A_FD_LASTY + c]:
        aux[lo.A_FD_SAME + c] += 1.0
    else:
        aux[lo.A_FD_SAME + c] = 0.0
        aux[lo.A_FD_REF0 + c] = yref
        aux[lo.A_FD_LASTY + c] = y
    stuck = (aux[lo.A_FD_SAME + c] >= p[lo.P_FD_STUCK_N + c]
             and abs(yref - aux[lo.A_FD_REF0 + c]) > p[lo.P_FD_STUCK_MOVE + c])
    bad = inconsistent or stuck
    if aux[lo.A_FD_FAILED + c] == 0.0 and not bad:
        # The healthy channel's usual e^2; one sample counts at most a hundredfold.
        a = p[lo.P_FD_BASE_ALPHA + c]
        aux[lo.A_FD_BASE + c] = (1.0 - a) * aux[lo.A_FD_BASE + c] + a * min(e2, 100.0 * usual)
        aux[lo.A_FD_BASEW + c] = (1.0 - a) * weight + a
    if aux[lo.A_FD_FAILED + c] != 0.0:
        # Taken back when consistent with the filter's prediction as it now stands: without
        # this channel its covariance has grown, and S says how far off the channel may be.
        # The estimate without this channel is biased by what remains (the camera's delay),
        # so the test is relaxed tenfold: a channel still faulty by more stays out.
        consistent = count >= w and s <= RECOVERY_RELAX * p[lo.P_FD_THR + c] and not stuck
        aux[lo.A_FD_GOOD + c] = aux[lo.A_FD_GOOD + c] + 1.0 if consistent else 0.0
        if aux[lo.A_FD_GOOD + c] >= p[lo.P_FD_RECOVER_N + c]:
            aux[lo.A_FD_FAILED + c] = 0.0
            _reset_window(aux, c)
            return False
        return True
    # Isolate the channel that departs most from its history: a fault on one channel makes
    # the others' innovations grow too, less.
    others = 0.0
    largest = True
    for j in range(lo.N_Y):
        if j != c:
            others += aux[lo.A_FD_FAILED + j]
            if aux[lo.A_FD_RATIO + j] > ratio and not stuck:
                largest = False
    # The linear encoder agreeing with the shaft encoder is not isolated on its innovations
    # (standby.pair_test): the estimate is what is wrong then. A frozen one still is.
    vetoed = c == lo.CH_ENCODER and not stuck and aux[lo.A_PAIR_AGREE] != 0.0
    # One channel at a time for the consistency test, which a model thrown off by the first
    # fault fails everywhere; a frozen channel is told by its own repeated samples, so it is
    # isolated beside another (spikes on the accelerometer, then a frozen encoder).
    if bad and (others == 0.0 or stuck) and largest and not vetoed:
        isolate_channel(aux, c)
        return True
    return False


@njit(cache=True)
def isolate_channel(aux: np.ndarray, c: int) -> None:
    """Mark channel c failed (the filter inflates P after this step) and restart its window."""
    aux[lo.A_FD_FAILED + c] = 1.0
    aux[lo.A_FD_NEW] = 1.0
    aux[lo.A_FD_GOOD + c] = 0.0
    aux[lo.A_FD_DETECTIONS + c] += 1.0
    _reset_window(aux, c)


@njit(cache=True)
def inflate_on_isolation(p: np.ndarray, aux: np.ndarray, P: np.ndarray) -> None:
    """After a step that isolated a channel: P += diag(P0), so the others pull the state back."""
    if aux[lo.A_FD_NEW] == 0.0:
        return
    aux[lo.A_FD_NEW] = 0.0
    for i in range(lo.N_X):
        P[i, i] += p[lo.P_FD_INFLATE + i]
