"""Zero-phase filtering by second-order sections, as ``scipy.signal.sosfiltfilt`` does it.

The signal (oddly extended at both ends unless ``padlen`` is 0) runs forward through the
sections from their steady state for its first value, then backward from the steady state for
the forward pass's last value; the extension is cut off again. The steady state is that of a
unit step (``sosfilt_zi``), scaled. Same operations in the same order as SciPy's, so the same
result to the last bit (tests/metrics/test_recursions.py).
"""

from __future__ import annotations

import numpy as np

from shaketable.metrics.recursions import sos_filter


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """The sections' states (sections, 2) in the steady state of a unit step."""
    sos = np.asarray(sos, dtype=np.float64)
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s in range(sos.shape[0]):
        b, a = sos[s, :3], sos[s, 3:]
        if a[0] != 1.0:
            b, a = b / a[0], a / a[0]
        # zi = A zi + B, A the companion matrix's transpose (scipy.signal.lfilter_zi)
        i_minus_a = np.eye(2) - np.array([[-a[1], -a[2]], [1.0, 0.0]]).T
        zi[s] = scale * np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])
        # b.sum() / a.sum() is the section's gain at DC: the next section's step height
        scale *= np.sum(sos[s, :3]) / np.sum(sos[s, 3:])
    return zi


def sosfiltfilt(sos: np.ndarray, x: np.ndarray, padlen: int | None = None) -> np.ndarray:
    """``x`` (1-D) filtered forward and backward by the sections ``sos``.

    Parameters
    ----------
    sos : ndarray, shape (sections, 6)
        Second-order sections, a0 = 1 (metrics/butterworth.py).
    x : ndarray
        The signal.
    padlen : int, optional
        Samples of odd extension at each end; None: SciPy's default, three times the number
        of taps.

    Returns
    -------
    ndarray
        The filtered signal, the length of ``x``.
    """
    sos = np.asarray(sos, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    n_sections = sos.shape[0]
    if padlen is None:
        ntaps = 2 * n_sections + 1 - min(int((sos[:, 2] == 0).sum()),
                                         int((sos[:, 5] == 0).sum()))
        padlen = 3 * ntaps
    if x.ndim != 1 or x.shape[0] <= padlen:
        raise ValueError(f"x has shape {x.shape}: expected a 1-D signal longer than the "
                         f"padding, {padlen} samples")
    ext = x
    if padlen > 0:
        ext = np.concatenate((2 * x[:1] - x[padlen:0:-1], x,
                              2 * x[-1:] - x[-2:-(padlen + 2):-1]))
    zi = sosfilt_zi(sos)
    y = sos_filter(sos, np.ascontiguousarray(ext), zi * ext[0])
    y = sos_filter(sos, np.ascontiguousarray(y[::-1]), zi * y[-1])[::-1]
    if padlen > 0:
        y = y[padlen:-padlen]
    return np.ascontiguousarray(y)
