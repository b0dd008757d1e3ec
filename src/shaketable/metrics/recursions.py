"""The per-sample recursions of the metrics: cascaded second-order sections and the SDOF filter.

Both are written in the order of operations of SciPy's compiled loops (``scipy.signal``'s
``_sosfilt`` and the direct form II transposed of ``lfilter``), so they give SciPy's results to
the last bit: the metrics of a run need these two recursions and nothing else of
``scipy.signal``, whose import costs more than a warm run's whole loop. SciPy stays the oracle
(tests/metrics/test_recursions.py).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# sets the cache folder before the kernels below (the one module of metrics/ that holds any,
# so the package's other users, the reports and studies, do not configure Numba's cache)
from shaketable import _numba_cache  # noqa: F401


@njit(cache=True)
def sos_filter(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> np.ndarray:
    """``x`` through the sections ``sos`` (n, 6) from the states ``zi`` (n, 2), updated in place.

    Each section is b0 b1 b2 1 a1 a2 (a0 = 1, as a designed filter's sections are).
    """
    y = np.empty_like(x)
    n_sections = sos.shape[0]
    for k in range(x.shape[0]):
        x_cur = x[k]
        for s in range(n_sections):
            x_new = sos[s, 0] * x_cur + zi[s, 0]
            zi[s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1]
            zi[s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
            x_cur = x_new
        y[k] = x_cur
    return y


@njit(cache=True)
def second_order_peaks(num: np.ndarray, den: np.ndarray, x: np.ndarray) -> np.ndarray:
    """max_k |u_j(k)| of the response u_j of each filter num[j] / den[j] (three taps each,
    den[j, 0] = 1) to ``x`` from rest: one oscillator of a response spectrum per row."""
    out = np.zeros(num.shape[0])
    for j in range(num.shape[0]):
        b0, b1, b2 = num[j, 0], num[j, 1], num[j, 2]
        a1, a2 = den[j, 1], den[j, 2]
        z0 = 0.0
        z1 = 0.0
        peak = 0.0
        for k in range(x.shape[0]):
            xk = x[k]
            y = z0 + b0 * xk
            z0 = z1 + xk * b1 - y * a1
            z1 = xk * b2 - y * a2
            m = abs(y)
            # np.max propagates NaN; so does this
            if m > peak or m != m:
                peak = m
        out[j] = peak
    return out


def warm() -> None:
    """Call each kernel once on scratch data: compiles it into the cache, or loads it."""
    x = np.zeros(4)
    sos_filter(np.zeros((1, 6)), x, np.zeros((1, 2)))
    second_order_peaks(np.zeros((1, 3)), np.ones((1, 3)), x)
