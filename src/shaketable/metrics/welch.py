"""Welch's power spectral density on NumPy: what ``scipy.signal.welch`` computes without trend
removal (``detrend=False``), with a periodic Hann window and a one-sided density.

The signal is cut into segments of ``nperseg`` samples overlapping by half, each is windowed
and transformed, and the squared magnitudes are averaged; the one-sided density doubles every
bin but DC and Nyquist. SciPy 1.17 computes the same through ``ShortTimeFFT``, whose sums run
in another order: the two agree to a few parts in 1e15, not to the bit
(tests/metrics/test_recursions.py).
"""

from __future__ import annotations

import numpy as np


def hann_periodic(n: int) -> np.ndarray:
    """The periodic Hann window of ``n`` samples (``scipy.signal.get_window("hann", n)``)."""
    fac = np.linspace(-np.pi, np.pi, n + 1)
    return (0.5 * np.cos(0.0 * fac) + 0.5 * np.cos(fac))[:-1]


def welch_psd(x: np.ndarray, fs_hz: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of ``x`` (1-D, unit^2/Hz) by Welch's method, Hann window, 50 % overlap.

    Parameters
    ----------
    x : ndarray
        The signal, sampled at ``fs_hz``.
    fs_hz : float
        Sample rate, Hz.
    nperseg : int
        Samples per segment; at most the signal's length.

    Returns
    -------
    (ndarray, ndarray)
        Frequencies (Hz) and the density at each.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or not 1 <= nperseg <= x.size:
        raise ValueError(f"nperseg = {nperseg!r} for a signal of shape {x.shape}: expected a "
                         "1-D signal at least one segment long")
    win = hann_periodic(nperseg)
    hop = nperseg - nperseg // 2
    n_segments = (x.size - nperseg // 2) // hop
    starts = hop * np.arange(n_segments)
    segments = x[starts[:, None] + np.arange(nperseg)] * win
    spectra = np.fft.rfft(segments, axis=-1)
    pxx = (spectra.real**2 + spectra.imag**2) / (fs_hz * np.sum(win * win))
    pxx[:, 1:-1 if nperseg % 2 == 0 else None] *= 2
    return np.fft.rfftfreq(nperseg, 1.0 / fs_hz), np.mean(pxx, axis=0)
