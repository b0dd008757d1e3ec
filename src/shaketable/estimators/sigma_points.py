"""Scaled sigma points (van der Merwe) and their weights (eqs. 37-38), corrected.

    lambda = alpha^2 (L + kappa) - L
    W0m = lambda / (L + lambda)
    W0c = lambda / (L + lambda) + (1 - alpha^2 + beta)      (eq. 37 prints "n - alpha^2")
    Wim = Wic = 1 / (2 (L + lambda)),  i = 1..2L
    chi_0 = x,  chi_i = x + sqrt(L + lambda) col_i(chol P),  chi_{L+i} = x - ...   (eq. 38)

The same points and weights as FilterPy's ``MerweScaledSigmaPoints(n, alpha, beta, kappa)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shaketable.estimators import layout as lo


@njit(cache=True)
def merwe_weights(p: np.ndarray, Wm: np.ndarray, Wc: np.ndarray) -> float:
    """Fill the 2L+1 weights from p's alpha, beta, kappa; return the spread sqrt(L + lambda)."""
    n = lo.N_X
    alpha = p[lo.P_UKF_ALPHA]
    beta = p[lo.P_UKF_BETA]
    kappa = p[lo.P_UKF_KAPPA]
    lam = alpha * alpha * (n + kappa) - n
    c = n + lam
    Wm[0] = lam / c
    Wc[0] = lam / c + (1.0 - alpha * alpha + beta)
    w = 0.5 / c
    for i in range(1, 2 * n + 1):
        Wm[i] = w
        Wc[i] = w
    return math.sqrt(c)


@njit(cache=True)
def sigma_points(x: np.ndarray, Lf: np.ndarray, spread: float, chi: np.ndarray) -> None:
    """chi (2L+1, L) from the mean x and the lower Cholesky factor Lf of P (eq. 38)."""
    n = lo.N_X
    for j in range(n):
        chi[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            d = spread * Lf[j, i]
            chi[1 + i, j] = x[j] + d
            chi[1 + n + i, j] = x[j] - d
