"""Min/max decimation: many samples to few points without hiding a peak.

A plot of 1 kHz data on a few hundred pixels must drop samples; dropping them by striding
(every n-th) or averaging hides exactly what an operator looks for, a spike. Here each bin of
``factor`` samples becomes two points, its minimum and its maximum, in the order they occurred,
so every extreme of the raw signal is on screen. All columns share one time axis (the plotting
library wants one x array per chart): bin ``b`` gives the times of its first and its middle
sample, and each column puts its earlier extreme at the first and its later one at the second
(a time error of at most one bin, never a value error). NaN samples are ignored; an all-NaN bin
gives NaN (a gap in the line).
"""

from __future__ import annotations

import numpy as np


def minmax(t: np.ndarray, y: np.ndarray, factor: int) -> tuple[np.ndarray, np.ndarray]:
    """Decimate ``y`` (n samples, or n x k columns) on times ``t`` by min/max in bins of
    ``factor`` samples. Returns (t2, y2) with two points per bin; a trailing partial bin is
    kept. ``factor`` <= 1 returns the input (as float arrays)."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    one = y.ndim == 1
    if one:
        y = y[:, None]
    n = t.shape[0]
    if y.shape[0] != n:
        raise ValueError(f"t has {n} samples, y has {y.shape[0]}: expected the same number")
    if factor <= 1 or n == 0:
        return t.copy(), (y[:, 0].copy() if one else y.copy())
    nb = -(-n // factor)
    pad = nb * factor - n
    if pad:
        y = np.vstack([y, np.full((pad, y.shape[1]), np.nan)])
    yb = y.reshape(nb, factor, -1)
    valid = ~np.isnan(yb)
    anyv = valid.any(axis=1)
    lo = np.where(valid, yb, np.inf)
    hi = np.where(valid, yb, -np.inf)
    imin = lo.argmin(axis=1)
    imax = hi.argmax(axis=1)
    vmin = np.take_along_axis(lo, imin[:, None, :], axis=1)[:, 0, :]
    vmax = np.take_along_axis(hi, imax[:, None, :], axis=1)[:, 0, :]
    vmin = np.where(anyv, vmin, np.nan)
    vmax = np.where(anyv, vmax, np.nan)
    first_is_min = imin <= imax
    a = np.where(first_is_min, vmin, vmax)
    b = np.where(first_is_min, vmax, vmin)
    out = np.empty((2 * nb, y.shape[1]))
    out[0::2] = a
    out[1::2] = b
    starts = np.arange(nb) * factor
    last = np.minimum(starts + factor - 1, n - 1)
    mid = np.minimum(starts + factor // 2, last)
    t2 = np.empty(2 * nb)
    t2[0::2] = t[starts]
    t2[1::2] = t[mid]
    return t2, (out[:, 0] if one else out)


def factor_for(n: int, points: int) -> int:
    """The bin size that brings ``n`` samples to at most ``points`` (two per bin)."""
    if points < 2:
        raise ValueError(f"points = {points}: expected at least 2")
    return max(1, -(-2 * n // points))
