"""Digital Butterworth filters as second-order sections, designed as ``scipy.signal.butter`` does.

The analog prototype's poles on the unit circle, the low-pass to low-, high- or band-pass
transformation, the bilinear transform with pre-warped edges, and SciPy's pairing of poles and
zeros into sections ("nearest": the poles closest to the unit circle last, each with its nearest
zeros). Each step repeats the operations of SciPy's ``iirfilter``, ``buttap``, ``lp2bp_zpk``,
``lp2hp_zpk``, ``bilinear_zpk`` and ``zpk2sos`` (BSD-3-Clause) in their order, so the sections
equal ``butter(order, edges, btype, fs=fs, output="sos")`` to the last bit (the SciPy version the
tests run against is the oracle: tests/metrics/test_recursions.py), without importing
``scipy.signal``.
"""

from __future__ import annotations

import numpy as np

BTYPES = ("lowpass", "highpass", "bandpass")


def butter_sos(order: int, edges_hz: float | tuple[float, float], btype: str, fs_hz: float
               ) -> np.ndarray:
    """A digital Butterworth filter's second-order sections.

    Parameters
    ----------
    order : int
        Filter order (a band-pass has twice as many poles).
    edges_hz : float or (float, float)
        Cut-off frequency, Hz; two (low, high) for a band-pass.
    btype : {"lowpass", "highpass", "bandpass"}
        Kind of filter.
    fs_hz : float
        Sample rate, Hz.

    Returns
    -------
    ndarray, shape (sections, 6)
        b0 b1 b2 a0 a1 a2 of each section, a0 = 1, the gain in the first section.
    """
    if btype not in BTYPES:
        raise ValueError(f"btype = {btype!r}: expected one of {', '.join(BTYPES)}")
    if int(order) != order or order < 1:
        raise ValueError(f"order = {order!r}: expected a positive integer")
    wn = np.asarray(edges_hz, dtype=np.float64) / (float(fs_hz) / 2)
    if np.any(wn <= 0) or np.any(wn >= 1):
        raise ValueError(f"edges_hz = {edges_hz!r}: expected 0 < edge < {fs_hz / 2:g} Hz "
                         "(the Nyquist frequency)")
    if (btype == "bandpass") != (wn.size == 2) or (wn.size == 2 and not wn[0] < wn[1]):
        raise ValueError(f"edges_hz = {edges_hz!r}: expected one edge for a {btype}, "
                         "two increasing ones for a bandpass")
    # the analog prototype (scipy.signal.buttap): the middle pole exactly real
    m = np.arange(-order + 1, order, 2, dtype=np.float64)
    p = -np.exp(1j * np.pi * m / (2 * order))
    z = np.asarray([], dtype=np.float64)
    k = 1.0
    fs = 2.0  # the edges are pre-warped for a unit half sample rate
    warped = 2 * fs * np.tan(np.pi * wn / fs)
    if btype == "lowpass":
        wo = float(warped)
        degree = p.shape[0] - z.shape[0]
        z, p, k = wo * z, wo * p, k * wo**degree
    elif btype == "highpass":
        wo = float(warped)
        degree = p.shape[0] - z.shape[0]
        k = k * np.real(np.prod(-z) / np.prod(-p))
        z = np.concatenate((wo / z, np.zeros(degree)))
        p = wo / p
    else:
        z, p, k = _lowpass_to_bandpass(z, p, k, float(np.sqrt(warped[0] * warped[1])),
                                       float(warped[1] - warped[0]))
    z, p, k = _bilinear(z, p, k, fs)
    return _zpk_to_sos(z, p, k)


def _lowpass_to_bandpass(z: np.ndarray, p: np.ndarray, k: float, wo: float, bw: float
                         ) -> tuple[np.ndarray, np.ndarray, float]:
    degree = p.shape[0] - z.shape[0]
    z = z.astype(np.complex128)  # promoted to the poles' type, as SciPy does
    z_lp = (z * bw / 2).astype(np.complex128)
    p_lp = (p * bw / 2).astype(np.complex128)
    z_bp = np.concatenate((z_lp + np.sqrt(z_lp**2 - wo**2), z_lp - np.sqrt(z_lp**2 - wo**2)))
    p_bp = np.concatenate((p_lp + np.sqrt(p_lp**2 - wo**2), p_lp - np.sqrt(p_lp**2 - wo**2)))
    return np.concatenate((z_bp, np.zeros(degree))), p_bp, k * bw**degree


def _bilinear(z: np.ndarray, p: np.ndarray, k: float, fs: float
              ) -> tuple[np.ndarray, np.ndarray, float]:
    degree = p.shape[0] - z.shape[0]
    fs2 = 2.0 * fs
    z_z = np.concatenate(((fs2 + z) / (fs2 - z), -np.ones(degree)))
    p_z = (fs2 + p) / (fs2 - p)
    return z_z, p_z, k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))


def _conjugate_pairs(z: np.ndarray) -> np.ndarray:
    """One of each conjugate pair (averaged), then the real values (SciPy's ``_cplxreal``)."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real = abs(z.imag) <= tol * abs(z)
    zr = z[real].real
    if len(zr) == len(z):
        return zr
    z = z[~real]
    zp, zn = z[z.imag > 0], z[z.imag < 0]
    if len(zp) != len(zn):
        raise ValueError("a complex value without its conjugate")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    for start, stop in zip(np.nonzero(diffs > 0)[0], np.nonzero(diffs < 0)[0] + 1, strict=True):
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise ValueError("a complex value without its conjugate")
    return np.concatenate(((zp + zn.conj()) / 2, zr))


def _nearest(fro: np.ndarray, to: complex, which: str) -> int:
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _poly(zeros: list) -> np.ndarray:
    """The monic polynomial of ``zeros``, real when they come in conjugate pairs."""
    seq = np.asarray(zeros)
    a = np.ones((1,), dtype=seq.dtype)
    one = np.ones_like(seq[0])
    for zero in seq:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    if np.iscomplexobj(a):
        roots = np.asarray(seq, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.real(a).copy()
    return a


def _section(z: list, p: list) -> np.ndarray:
    sos = np.zeros(6)
    b, a = _poly(z), _poly(p)
    sos[3 - len(b):3] = b
    sos[6 - len(a):6] = a
    return sos


def _zpk_to_sos(z: np.ndarray, p: np.ndarray, k: float) -> np.ndarray:
    """SciPy's ``zpk2sos`` with its digital default pairing, "nearest"."""
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p = np.concatenate((p, [0.0]))
        z = np.concatenate((z, [0.0]))
    z = _conjugate_pairs(z)
    p = _conjugate_pairs(p)
    k = np.asarray(k).real

    def worst(q: np.ndarray) -> int:  # the closest to the unit circle
        return int(np.argmin(np.abs(1 - np.abs(q))))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        i = worst(p)
        p1 = p[i]
        p = np.delete(p, i)
        if np.isreal(p1) and np.isreal(p).sum() == 0:
            i = _nearest(z, p1, "real")
            z1 = z[i]
            z = np.delete(z, i)
            sos[si] = _section([z1, 0], [p1, 0])
        elif (len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1
              and np.isreal(z).sum() == 1):
            i = _nearest(z, p1, "complex")
            z1 = z[i]
            z = np.delete(z, i)
            sos[si] = _section([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                real = np.flatnonzero(np.isreal(p))
                i = int(real[worst(p[real])])
                p2 = p[i]
                p = np.delete(p, i)
            else:
                p2 = p1.conj()
            if len(z) == 0:
                sos[si] = _section([], [p1, p2])
                continue
            i = _nearest(z, p1, "any")
            z1 = z[i]
            z = np.delete(z, i)
            if not np.isreal(z1):
                sos[si] = _section([z1, z1.conj()], [p1, p2])
            elif len(z) > 0:
                i = _nearest(z, p1, "real")
                z2 = z[i]
                z = np.delete(z, i)
                sos[si] = _section([z1, z2], [p1, p2])
            else:
                sos[si] = _section([z1], [p1, p2])
    sos[0][:3] *= k
    return sos

