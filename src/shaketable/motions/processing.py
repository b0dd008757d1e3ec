"""Turn a ground-acceleration record into a table reference: x, v, a at the control rate.

The chain (see docs/motions.md for the reasoning behind every choice):

1. optional crop to ``[start_s, start_s + duration_s]`` of the record;
2. baseline correction: the least-squares straight line through the acceleration is removed
   (instrument offset and the slow drift that would integrate into a parabola of displacement);
3. cosine (Tukey) taper of ``taper_s`` at both ends, so that the record starts and ends at zero
   acceleration even when it was cropped in strong shaking;
4. zero padding of ``1.5 * order / highpass_hz`` seconds at each end (Boore 2005), so that the
   acausal filter's response has room to die out instead of wrapping or being truncated;
5. zero-phase Butterworth band-pass (``sosfiltfilt``, so the effective order is ``2 * order``
   and the corners are the -6 dB points): high-pass ``highpass_hz`` (0.1 Hz by default) removes
   the long-period content the table's stroke cannot hold and makes the displacement return
   to zero; low-pass ``lowpass_hz`` (25 Hz, at most 0.8 x the record's Nyquist frequency)
   keeps the reference inside what an electric table can track;
6. resampling of the acceleration to ``rate_hz`` (1 kHz) by polyphase filtering (exact rational
   ratios) or, for odd time steps, by a cubic spline -- the signal is band-limited far below
   both rates, so either is accurate;
7. integration at ``rate_hz`` (trapezoid) to velocity and displacement, so that a, v and x are
   consistent on the control grid itself;
8. trim to the record plus a quiet lead-in and lead-out of ``pad_s``, then a final
   displacement correction: a cubic (Hermite) that zeroes x and v at both ends is subtracted,
   and a quintic smoothstep ramp over the lead-in/out brings x, v and a smoothly to rest; v and
   a are corrected by the product rule, not by numerical differentiation, so all three agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from shaketable.errors import ConfigError, MotionError
from shaketable.memory import require_memory
from shaketable.motions.readers import GroundMotion
from shaketable.params import require_nonnegative, require_positive
from shaketable.units import G

__all__ = ["DEFAULTS", "Reference", "process"]

# Documented defaults of :func:`process` (docs/motions.md).
DEFAULTS: dict[str, float] = {
    "rate_hz": 1000.0,
    "highpass_hz": 0.1,
    "lowpass_hz": 25.0,
    "order": 4,
    "taper_s": 1.0,
    "pad_s": 2.0,
}


@dataclass(frozen=True, eq=False)
class Reference:
    """A table reference on a uniform grid: time, displacement, velocity, acceleration (SI).

    The arrays are read-only float64 copies of equal length; ``t_s[k] = k * dt_s``.

    Attributes
    ----------
    t_s, x_m, v_m_s, a_m_s2 : ndarray
        Time (s), displacement (m), velocity (m/s) and acceleration (m/s^2).
    dt_s : float
        The sample interval.
    name : str
        The record's name.
    metadata : dict
        The record's metadata and the processing's settings (filters, scale factors).
    """

    t_s: np.ndarray
    x_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    dt_s: float
    name: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"reference {self.name!r}"
        try:
            require_positive(f"{where}: dt_s", self.dt_s)
        except ConfigError as exc:
            raise MotionError(str(exc)) from None
        arrays = {}
        for key in ("t_s", "x_m", "v_m_s", "a_m_s2"):
            arr = np.array(getattr(self, key), dtype=np.float64, copy=True)
            if arr.ndim != 1 or arr.size < 2:
                raise MotionError(
                    f"{where}: {key} of shape {arr.shape}: expected a 1-D series of at least "
                    "2 samples; give the whole series"
                )
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise MotionError(
                    f"{where}: {key}[{int(bad[0])}] = {float(arr[bad[0]]):g}: expected finite "
                    "values; repair the series"
                )
            arrays[key] = arr
        sizes = {k: a.size for k, a in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise MotionError(
                f"{where}: series lengths differ {sizes}: expected equal lengths; "
                "build t, x, v, a on one grid"
            )
        t = arrays["t_s"]
        grid = t[0] + self.dt_s * np.arange(t.size)
        if np.max(np.abs(t - grid)) > 1e-6 * self.dt_s + 1e-12 * abs(t[-1]):
            raise MotionError(
                f"{where}: t_s is not a uniform grid of step dt_s = {float(self.dt_s):g}; "
                "resample onto t = k * dt_s"
            )
        for key, arr in arrays.items():
            arr.flags.writeable = False
            object.__setattr__(self, key, arr)
        object.__setattr__(self, "dt_s", float(self.dt_s))
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def n(self) -> int:
        return int(self.t_s.size)

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.dt_s

    @property
    def duration_s(self) -> float:
        return (self.n - 1) * self.dt_s

    @property
    def record_end_s(self) -> float:
        """The time at which the record ends and the run-out at rest begins; the reference's
        end when it was not made by :func:`process`."""
        m = self.metadata
        if "record_start_in_reference_s" not in m or "duration_s" not in m:
            return self.duration_s
        end = (m["record_start_in_reference_s"] + m["duration_s"]) / m.get("time_scale", 1.0)
        return float(min(end, self.duration_s))

    @property
    def pga_m_s2(self) -> float:
        return float(np.max(np.abs(self.a_m_s2)))

    @property
    def pgv_m_s(self) -> float:
        return float(np.max(np.abs(self.v_m_s)))

    @property
    def pgd_m(self) -> float:
        return float(np.max(np.abs(self.x_m)))

    def peaks(self) -> dict[str, float]:
        """Peak |x| (m), |v| (m/s), |a| (m/s^2) and PGA in g."""
        return {
            "pgd_m": self.pgd_m,
            "pgv_m_s": self.pgv_m_s,
            "pga_m_s2": self.pga_m_s2,
            "pga_g": self.pga_m_s2 / G,
        }

    def __repr__(self) -> str:
        return (
            f"Reference(name={self.name!r}, dt_s={self.dt_s:g}, n={self.n}, "
            f"pgd_m={self.pgd_m:.4g}, pgv_m_s={self.pgv_m_s:.4g}, pga_m_s2={self.pga_m_s2:.4g})"
        )


def _cosine_taper(n: int, n_taper: int) -> np.ndarray:
    """Ones with half-cosine ramps of ``n_taper`` samples at both ends (0 at the end samples)."""
    w = np.ones(n)
    if n_taper > 0:
        ramp = 0.5 * (1.0 - np.cos(np.pi * np.arange(n_taper) / n_taper))
        w[:n_taper] = ramp
        w[n - n_taper :] = ramp[::-1]
    return w


def _smoothstep(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep S(u) = 10u^3 - 15u^4 + 6u^5 and its first two derivatives in u.

    S, S' and S'' are 0 at u = 0 and S = 1, S' = S'' = 0 at u = 1: multiplying x by it brings
    x, v and a to rest together.
    """
    u = np.clip(u, 0.0, 1.0)
    s = u**3 * (10.0 - 15.0 * u + 6.0 * u**2)
    ds = 30.0 * u**2 * (1.0 - u) ** 2
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return s, ds, dds


def _resample(a: np.ndarray, dt_s: float, rate_hz: float) -> np.ndarray:
    """``a`` sampled at ``dt_s`` onto the grid k / rate_hz starting at the same instant."""
    from scipy import signal
    from scipy.interpolate import CubicSpline

    ratio = Fraction(dt_s * rate_hz).limit_denominator(1000)
    if ratio == 1:
        return a.copy()
    if abs(float(ratio) - dt_s * rate_hz) <= 1e-9 * dt_s * rate_hz:
        up, down = ratio.numerator, ratio.denominator
        out = signal.resample_poly(a, up, down)
        n_out = math.floor((a.size - 1) * up / down) + 1
        return out[:n_out]
    t_in = np.arange(a.size) * dt_s
    t_out = np.arange(math.floor(t_in[-1] * rate_hz + 1e-9) + 1) / rate_hz
    return CubicSpline(t_in, a)(t_out)


def _require_memory(gm: GroundMotion, n_padded: int, rate_hz: float) -> None:
    """Refuse a record whose processing cannot fit the machine before allocating it (a time
    step of 1e-9 s pads to 6e10 samples). The peak, measured with tracemalloc on Kobe at two
    time steps: about 6 arrays of the padded record (the band-pass) or 24-29 of it resampled
    (the integration and the end correction), whichever is larger."""
    n_resampled = n_padded * gm.dt_s * rate_hz
    require_memory(8 * max(6 * n_padded, 30 * n_resampled),
                   f"{gm.name!r} ({gm.accel_m_s2.size} samples at dt = {gm.dt_s:g} s, padded "
                   f"for the filter to {n_padded} samples)",
                   "expected a record of usual length and time step (e.g. dt = 0.005 s); "
                   "check its time column (or its dt)", MotionError)


def process(
    gm: GroundMotion,
    rate_hz: float = DEFAULTS["rate_hz"],
    *,
    highpass_hz: float = DEFAULTS["highpass_hz"],
    lowpass_hz: float = DEFAULTS["lowpass_hz"],
    order: int = int(DEFAULTS["order"]),
    taper_s: float = DEFAULTS["taper_s"],
    pad_s: float = DEFAULTS["pad_s"],
    start_s: float = 0.0,
    duration_s: float | None = None,
) -> Reference:
    """The table reference (t, x, v, a at ``rate_hz``) of record ``gm``; see the module doc.

    Parameters
    ----------
    gm : GroundMotion
        The record.
    rate_hz : float
        The reference's sample rate (the control rate, 1 kHz).
    highpass_hz, lowpass_hz : float
        The band-pass corners applied to the acceleration.
    order : int
        The Butterworth filters' order (applied forward and backward).
    taper_s : float
        Length of the cosine tapers at both ends.
    pad_s : float
        Rest before and after the record (lead-in and run-out).
    start_s : float
        Start of the crop, in the record's time.
    duration_s : float, optional
        Crop the record to this many seconds from ``start_s``; the crop is tapered, so the
        reference still starts and ends at rest.

    Returns
    -------
    Reference
        x, v and a consistent with each other, starting and ending at rest; record time
        ``start_s`` is reference time ``pad_s``.
    """
    # SciPy's signal, integrate and interpolate packages cost a second to import: only a
    # record that is processed (not read back from the reference cache) pays for them
    from scipy import signal
    from scipy.integrate import cumulative_trapezoid

    require_positive("rate_hz", rate_hz)
    require_positive("highpass_hz", highpass_hz)
    require_positive("lowpass_hz", lowpass_hz)
    require_nonnegative("taper_s", taper_s)
    require_nonnegative("pad_s", pad_s)
    require_nonnegative("start_s", start_s)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
        raise ConfigError(f"order = {order!r}: expected an integer in [1, 8]; fix the value")
    if duration_s is not None:
        require_positive("duration_s", duration_s)

    dt = gm.dt_s
    fs = 1.0 / dt
    a = np.asarray(gm.accel_m_s2, dtype=np.float64)

    # 1. crop
    i0 = round(start_s / dt)
    if i0 >= a.size - 1:
        raise MotionError(
            f"start_s = {start_s:g} s is past the end of {gm.name!r} ({gm.duration_s:.3f} s); "
            "choose an earlier start"
        )
    i1 = a.size if duration_s is None else min(a.size, i0 + round(duration_s / dt) + 1)
    a = a[i0:i1].copy()
    crop_peak = float(np.max(np.abs(a)))
    if a.size < 4:
        kept = "holds" if duration_s is None else f"cropped to {duration_s:g} s keeps"
        raise MotionError(
            f"{gm.name!r} {kept} only {a.size} samples (dt = {dt:g} s): expected at least 4 "
            f"to filter and integrate; give a longer "
            f"{'record' if duration_s is None else 'duration'}"
        )

    # Corners: the low-pass must sit below both Nyquist frequencies, with room for the roll-off.
    lp = min(lowpass_hz, 0.8 * 0.5 * fs, 0.8 * 0.5 * rate_hz)
    if highpass_hz >= lp and 0.8 * 0.5 * fs <= highpass_hz:
        # The record's own sampling is the cause, not a setting the user chose.
        raise MotionError(
            f"{gm.name!r}: time step dt = {dt:g} s leaves a usable band (0.8 x Nyquist) up to "
            f"{0.4 * fs:.4g} Hz, not above the processing's {highpass_hz:g} Hz high-pass: "
            "expected a record sampled at 1 Hz or faster; check its time column (or its dt)"
        )
    if highpass_hz >= lp:
        raise ConfigError(
            f"highpass_hz = {highpass_hz:g} is not below the effective low-pass corner "
            f"{lp:.4g} Hz (lowpass_hz, limited to 0.8 x Nyquist); lower highpass_hz"
        )

    # 2. baseline: remove the least-squares line (offset and drift of the instrument).
    a = signal.detrend(a, type="linear")
    # 3. taper: at most 10 % of the record at each end, so a short crop keeps its middle.
    n_taper = min(round(taper_s * fs), a.size // 10)
    a = a * _cosine_taper(a.size, n_taper)
    # 4. pad for the acausal filter (Boore 2005: T_pad = 1.5 n / f_c).
    n_pad = math.ceil(1.5 * order / highpass_hz * fs)
    _require_memory(gm, a.size + 2 * n_pad, rate_hz)
    a = np.concatenate([np.zeros(n_pad), a, np.zeros(n_pad)])
    # 5. zero-phase band-pass; the zero pads make padtype unnecessary.
    sos = signal.butter(order, [highpass_hz, lp], btype="bandpass", fs=fs, output="sos")
    a = signal.sosfiltfilt(sos, a, padtype=None)

    # 6. resample to the control rate.
    h = 1.0 / rate_hz
    a_r = _resample(a, dt, rate_hz)
    # 7. integrate on the control grid.
    v_r = cumulative_trapezoid(a_r, dx=h, initial=0.0)
    x_r = cumulative_trapezoid(v_r, dx=h, initial=0.0)

    # 8. trim to the record plus the lead-in/out, then bring the ends exactly to rest.
    k_rec0 = round(n_pad * dt * rate_hz)
    k_rec1 = round((n_pad + i1 - i0 - 1) * dt * rate_hz)
    n_lead = round(pad_s * rate_hz)
    k0, k1 = max(0, k_rec0 - n_lead), min(a_r.size - 1, k_rec1 + n_lead)
    a_t, v_t, x_t = a_r[k0 : k1 + 1], v_r[k0 : k1 + 1], x_r[k0 : k1 + 1]
    n = a_t.size
    T = (n - 1) * h
    tau = np.arange(n) * h

    # Cubic Hermite p with p(0) = x0, p'(0) = v0, p(T) = x1, p'(T) = v1 (subtracting it zeroes
    # both ends; its curvature is tiny over a whole record, so the acceleration barely changes).
    x0, v0, x1, v1 = x_t[0], v_t[0], x_t[-1], v_t[-1]
    u = tau / T
    # Hermite basis h.., its derivatives d.. and second derivatives e.. in u.
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    d00, d10 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1
    d01, d11 = -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
    e00, e10, e01, e11 = 12 * u - 6, 6 * u - 4, -12 * u + 6, 6 * u - 2
    p = h00 * x0 + h10 * T * v0 + h01 * x1 + h11 * T * v1
    dp = (d00 * x0 + d10 * T * v0 + d01 * x1 + d11 * T * v1) / T
    ddp = (e00 * x0 + e10 * T * v0 + e01 * x1 + e11 * T * v1) / T**2
    x_c, v_c, a_c = x_t - p, v_t - dp, a_t - ddp

    # Quintic ramps over the lead-in and lead-out: w = S(in) * S(out), product rule for v, a.
    if n_lead > 0 and 2 * n_lead < n:
        ramp_T = n_lead * h
        s_in, ds_in, dds_in = _smoothstep(tau / ramp_T)
        s_out, ds_out, dds_out = _smoothstep((T - tau) / ramp_T)
        w = s_in * s_out
        dw = (ds_in * s_out - s_in * ds_out) / ramp_T
        ddw = (dds_in * s_out - 2.0 * ds_in * ds_out + s_in * dds_out) / ramp_T**2
        x_c, v_c, a_c = w * x_c, dw * x_c + w * v_c, ddw * x_c + 2.0 * dw * v_c + w * a_c

    # A record whose motion lies outside the band (a constant offset, a drift) keeps only
    # rounding noise, which scaling to the envelope would blow up by 1e13.
    kept_peak = float(np.max(np.abs(a_c)))
    if crop_peak > 0 and kept_peak < 1e-6 * crop_peak:
        raise MotionError(
            f"{gm.name!r}: the band-pass {highpass_hz:g}-{lp:.4g} Hz keeps {kept_peak:.3g} m/s^2 "
            f"of its peak {crop_peak:.3g} m/s^2: expected a record with motion in that band "
            "(this one is an offset or a drift); check the record")

    meta: dict[str, Any] = {
        "record": gm.name,
        "record_source": gm.source,
        "record_dt_s": dt,
        "record_npts": gm.npts,
        "record_pga_m_s2": gm.pga_m_s2,
        "rate_hz": float(rate_hz),
        "highpass_hz": float(highpass_hz),
        "lowpass_hz": float(lp),
        "filter": f"Butterworth band-pass, order {order}, zero-phase (sosfiltfilt)",
        "taper_s": n_taper * dt,
        "pad_s": n_lead * h,
        "start_s": i0 * dt,
        "duration_s": (i1 - i0 - 1) * dt,
        "record_start_in_reference_s": (k_rec0 - k0) * h,
        # Size of the end correction: large values mean the high-pass corner is too low.
        "end_correction_m": float(np.max(np.abs(p))),
        "record_metadata": dict(gm.metadata),
    }
    return Reference(
        t_s=np.arange(n) * h,
        x_m=x_c,
        v_m_s=v_c,
        a_m_s2=a_c,
        dt_s=h,
        name=gm.name,
        metadata=meta,
    )
