"""The H1 frequency-response estimate with its coherence, resonances and usable band.

H1(f) = G_xy(f) / G_xx(f) (Bendat and Piersol, Random Data, sec. 9.2): cross spectrum of drive x
and response y over the drive's auto spectrum, both Welch averages (Hann windows, 50 % overlap,
scipy.signal.csd/welch with the same segments). H1 is unbiased by noise on the response, which
is where the twin's noise is (quantisation, current ripple): the drive is known exactly.
The ordinary coherence gamma^2 = |G_xy|^2 / (G_xx G_yy) says which share of the response's power
is linearly explained by the drive at each frequency; where it is high the estimate's random
error is small (normalised error of |H| about sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d))).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal


@dataclass(frozen=True)
class FRF:
    """One estimated response: frequency (Hz), complex H1, coherence, averages used."""

    f_hz: np.ndarray
    h: np.ndarray
    coherence: np.ndarray
    n_averages: int
    excited_hz: tuple[float, float] | None = None  # the excitation's band, where H means anything

    @property
    def magnitude_db(self) -> np.ndarray:
        return 20.0 * np.log10(np.maximum(np.abs(self.h), 1e-300))

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.unwrap(np.angle(self.h)))

    def at(self, f_hz: np.ndarray) -> np.ndarray:
        """H interpolated (real and imaginary parts linearly) at ``f_hz``; 0 outside."""
        re = np.interp(f_hz, self.f_hz, self.h.real, left=0.0, right=0.0)
        im = np.interp(f_hz, self.f_hz, self.h.imag, left=0.0, right=0.0)
        return re + 1j * im

    def coherence_at(self, f_hz: np.ndarray) -> np.ndarray:
        return np.interp(f_hz, self.f_hz, self.coherence, left=0.0, right=0.0)


def h1_estimate(drive: np.ndarray, response: np.ndarray, dt_s: float,
                nperseg: int = 4096, overlap: float = 0.5) -> FRF:
    """H1 and coherence of ``response`` to ``drive`` (equal lengths, sampled at 1 / dt_s)."""
    x = np.asarray(drive, dtype=float)
    y = np.asarray(response, dtype=float)
    nperseg = min(nperseg, x.size)
    noverlap = int(overlap * nperseg)
    fs = 1.0 / dt_s
    kw = dict(fs=fs, window="hann", nperseg=nperseg, noverlap=noverlap, detrend="constant")
    f, gxx = signal.welch(x, **kw)
    _, gyy = signal.welch(y, **kw)
    _, gxy = signal.csd(x, y, **kw)  # conj(X) Y averaged: H1 = Gxy / Gxx
    with np.errstate(divide="ignore", invalid="ignore"):
        h = np.where(gxx > 0, gxy / gxx, 0.0)
        coh = np.where((gxx > 0) & (gyy > 0), np.abs(gxy) ** 2 / (gxx * gyy), 0.0)
    n_avg = 1 + (x.size - nperseg) // (nperseg - noverlap)
    return FRF(f, h, np.clip(coh.real, 0.0, 1.0), int(n_avg))


def usable_band(frf: FRF, threshold: float = 0.9, within_hz: tuple[float, float] | None = None
                ) -> tuple[float, float] | None:
    """The widest contiguous frequency range where coherence >= threshold.

    Only inside ``within_hz`` (default: the band the excitation covered): below and above it the
    coherence of slow drifts or of nothing at all is meaningless.
    """
    within_hz = within_hz or frf.excited_hz
    ok = frf.coherence >= threshold
    if within_hz is not None:
        ok &= (frf.f_hz >= within_hz[0]) & (frf.f_hz <= within_hz[1])
    best: tuple[int, int] | None = None
    i = 0
    n = ok.size
    while i < n:
        if ok[i]:
            j = i
            while j + 1 < n and ok[j + 1]:
                j += 1
            if best is None or j - i > best[1] - best[0]:
                best = (i, j)
            i = j + 1
        else:
            i += 1
    if best is None or best[1] == best[0]:
        return None
    return float(frf.f_hz[best[0]]), float(frf.f_hz[best[1]])


# A resonance is a local feature: its prominence is measured against the lowest |H| within
# half an octave on either side (a mode with damping below about 0.3 has fallen to its flanks
# there), not against a base the noise has drifted to far away.
PEAK_WINDOW_RATIO = 2.0**0.5


def gain_error_db(coherence: np.ndarray, n_averages: int) -> np.ndarray:
    """Standard deviation of |H1| in dB: 20/ln 10 x sqrt(1 - g^2) / (|g| sqrt(2 n_d)), the
    normalised random error of the gain factor (Bendat and Piersol, Random Data, eq. 9.90)."""
    g2 = np.clip(np.asarray(coherence, dtype=float), 1e-12, 1.0)
    return 20.0 / np.log(10.0) * np.sqrt(1.0 - g2) / np.sqrt(g2 * 2.0 * max(n_averages, 1))


def _local_prominence(y: np.ndarray, f: np.ndarray, p: int, ratio: float) -> tuple[float, int]:
    """scipy's prominence of the peak at ``p``, its bases searched only within f/ratio..f*ratio
    (and, as scipy does, not past a higher sample): (prominence, index of the higher base)."""
    lo = int(np.searchsorted(f, f[p] / ratio))
    hi = int(np.searchsorted(f, f[p] * ratio, "right")) - 1
    bases = []
    for step, stop in ((-1, lo), (1, hi)):
        i, base = p, p
        while i != stop and 0 <= i + step < y.size and y[i + step] <= y[p]:
            i += step
            if y[i] < y[base]:
                base = i
        bases.append(base)
    base = max(bases, key=lambda i: y[i])
    return float(y[p] - y[base]), base


def resonances(frf: FRF, band_hz: tuple[float, float] | None, prominence_db: float = 2.0,
               count: int = 3, min_coherence: float = 0.5, alpha: float = 0.05) -> list[float]:
    """The first ``count`` peaks of |H| (dB) inside the band that stand out of the estimate's
    random error.

    Searched where the coherence is at least ``min_coherence``, not only in the usable band: a
    specimen's resonance is exactly where the coherence dips (its response is least linear in
    the drive), and it must still be found. A peak counts when its local prominence
    (:data:`PEAK_WINDOW_RATIO`) is at least ``prominence_db`` and at least z times the random
    error of the difference between the peak and its base (:func:`gain_error_db` at both),
    z the one-sided normal quantile of ``alpha`` / the number of frequencies searched: a
    noise-only estimate then shows no peak in 1 - ``alpha`` of the cases (Bonferroni).
    """
    if band_hz is None:
        return []
    sel = ((frf.f_hz >= band_hz[0]) & (frf.f_hz <= band_hz[1])
           & (frf.coherence >= min_coherence))
    idx = np.flatnonzero(sel)
    if idx.size < 3:
        return []
    from scipy.stats import norm

    y, f = frf.magnitude_db[idx], frf.f_hz[idx]
    err = gain_error_db(frf.coherence[idx], frf.n_averages)
    z = float(norm.isf(alpha / idx.size))
    found = []
    for p in signal.find_peaks(y)[0]:
        prom, base = _local_prominence(y, f, int(p), PEAK_WINDOW_RATIO)
        if prom >= max(prominence_db, z * float(np.hypot(err[p], err[base]))):
            found.append(float(f[p]))
    return found[:count]
