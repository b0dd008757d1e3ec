"""Chattering of a control command: RMS (the paper's Table 6) and high-frequency content.

The paper quantifies chattering as the RMS of the control input over 10-15 s of the Kobe
record (Table 6). That number also contains the useful, low-frequency part of the command
(the inertia's feedforward), so :func:`hf_power_pct` adds the share of the command's power above
a cut-off well above the earthquake band: the part that only wears the drive and excites the
structure. The default cut-off, 25 Hz, is above the band of the scaled records (their energy
lies below about 10-15 Hz; the structure's mode is 5 Hz) and below the 500 Hz Nyquist frequency
of the 1 kHz loop, where sign() switching puts its power.
"""

from __future__ import annotations

import numpy as np

from shaketable.errors import ShaketableError
from shaketable.metrics.butterworth import butter_sos
from shaketable.metrics.welch import welch_psd
from shaketable.metrics.zero_phase import sosfiltfilt

DEFAULT_CUTOFF_HZ = 25.0


def _check(t: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    if t.ndim != 1 or u.shape != t.shape or t.size < 2:
        raise ShaketableError(
            f"t and u have shapes {t.shape} and {u.shape}: expected two 1-D arrays of the same "
            "length >= 2; pass the logged time and command"
        )
    return t, u


def command_rms(t: np.ndarray, u: np.ndarray) -> float:
    """RMS of the command over the whole record (same unit as ``u``)."""
    _, u = _check(t, u)
    return float(np.sqrt(np.mean(u * u)))


def window_rms(t: np.ndarray, u: np.ndarray, t0: float = 10.0, t1: float = 15.0) -> float:
    """RMS of the command over ``t0 <= t < t1`` (the paper's Table 6 window: 10-15 s)."""
    t, u = _check(t, u)
    sel = (t >= t0) & (t < t1)
    if not np.any(sel):
        raise ShaketableError(
            f"window [{t0}, {t1}) s holds no samples (record spans {t[0]:.3f}-{t[-1]:.3f} s): "
            "choose a window inside the record"
        )
    return float(np.sqrt(np.mean(u[sel] ** 2)))


def hf_power_pct(t: np.ndarray, u: np.ndarray, cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> float:
    """Share (%) of the command's power above ``cutoff_hz``, after removing the mean.

    Welch's method (Hann window, segments of about 1 s or the record if shorter, 50 % overlap),
    integrated over the one-sided PSD; ``t`` must be uniformly sampled.
    """
    t, u = _check(t, u)
    dt = float(np.median(np.diff(t)))
    if not dt > 0.0:
        raise ShaketableError("t is not increasing: pass the logged sample times")
    fs = 1.0 / dt
    if not 0.0 < cutoff_hz < 0.5 * fs:
        raise ShaketableError(
            f"cutoff_hz = {cutoff_hz!r}: expected a value in (0, {0.5 * fs:g}) Hz (Nyquist); "
            "fix the cut-off"
        )
    x = u - np.mean(u)
    nper = int(min(x.size, max(16, round(fs))))
    f, pxx = welch_psd(x, fs, nper)
    total = float(np.sum(pxx))
    if total <= 0.0:
        return 0.0
    return float(100.0 * np.sum(pxx[f > cutoff_hz]) / total)


def window_hf_rms(t: np.ndarray, u: np.ndarray, t0: float = 10.0, t1: float = 15.0,
                  cutoff_hz: float = DEFAULT_CUTOFF_HZ) -> float:
    """RMS over ``t0 <= t < t1`` of the command's part above ``cutoff_hz``: the chattering proper.

    A zero-phase 4th-order Butterworth high-pass over the whole record (so the window has no
    filter transient), then the window's RMS. Unlike :func:`window_rms` it leaves out the useful
    low-frequency command (feedforward) that every controller shares.
    """
    t, u = _check(t, u)
    fs = 1.0 / float(np.median(np.diff(t)))
    if not 0.0 < cutoff_hz < 0.5 * fs:
        raise ShaketableError(
            f"cutoff_hz = {cutoff_hz!r}: expected a value in (0, {0.5 * fs:g}) Hz (Nyquist); "
            "fix the cut-off"
        )
    sos = butter_sos(4, cutoff_hz, "highpass", fs)
    hf = sosfiltfilt(sos, u - np.mean(u)) if u.size > 30 else u - np.mean(u)
    sel = (t >= t0) & (t < t1)
    if not np.any(sel):
        raise ShaketableError(
            f"window [{t0}, {t1}) s holds no samples (record spans {t[0]:.3f}-{t[-1]:.3f} s): "
            "choose a window inside the record"
        )
    return float(np.sqrt(np.mean(hf[sel] ** 2)))
