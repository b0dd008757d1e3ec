"""Small dense linear algebra written out for Numba (5x5 states, up to 3x3 innovations).

``np.linalg`` inside a Numba kernel goes through LAPACK with allocation and checks that cost
more than the arithmetic at these sizes; explicit loops on tiny matrices compile to tight code.
Every routine works on caller-provided arrays and the leading ``n`` rows/columns.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def cholesky_lower(A: np.ndarray, L: np.ndarray, n: int) -> bool:
    """Lower Cholesky factor of the leading n x n block of symmetric A into L (A = L L^T).

    Returns False (L then undefined) when a pivot is not positive and finite, i.e. A is not
    numerically positive definite; the caller repairs A and retries.
    """
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
        for i in range(j):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def cholesky_solve(L: np.ndarray, B: np.ndarray, X: np.ndarray, n: int, m: int) -> None:
    """Solve (L L^T) X = B for X (n x m), L lower from :func:`cholesky_lower`."""
    for c in range(m):
        # forward: L z = b
        for i in range(n):
            t = B[i, c]
            for k in range(i):
                t -= L[i, k] * X[k, c]
            X[i, c] = t / L[i, i]
        # backward: L^T x = z
        for i in range(n - 1, -1, -1):
            t = X[i, c]
            for k in range(i + 1, n):
                t -= L[k, i] * X[k, c]
            X[i, c] = t / L[i, i]


@njit(cache=True)
def symmetrize(P: np.ndarray, n: int) -> None:
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v


@njit(cache=True)
def all_finite(P: np.ndarray, n: int) -> bool:
    for i in range(n):
        for j in range(n):
            if not math.isfinite(P[i, j]):
                return False
    return True


@njit(cache=True)
def repair_spd(P: np.ndarray, L: np.ndarray, n: int, jitter_rel: float) -> int:
    """Make P symmetric positive definite and leave its Cholesky factor in L.

    Symmetrise; if the factorisation fails, add a growing jitter (jitter_rel times the largest
    diagonal, times 10 on each retry) to the diagonal; as a last resort, drop the correlations
    (P = diag(|P_ii|) + jitter). Returns the number of repairs made (0 if P was already fine).
    """
    symmetrize(P, n)
    if cholesky_lower(P, L, n):
        return 0
    scale = 0.0
    for i in range(n):
        a = abs(P[i, i])
        if math.isfinite(a) and a > scale:
            scale = a
    if scale <= 0.0:
        scale = 1.0
    jit = jitter_rel * scale
    added = 0.0
    for _ in range(8):
        for i in range(n):
            P[i, i] += jit - added
        added = jit
        if cholesky_lower(P, L, n):
            return 1
        jit *= 10.0
    # last resort: keep the variances, drop the correlations
    for i in range(n):
        d = abs(P[i, i])
        if not math.isfinite(d):
            d = scale
        for j in range(n):
            P[i, j] = 0.0
        P[i, i] = d + jitter_rel * scale
    cholesky_lower(P, L, n)
    return 1


@njit(cache=True)
def matmul(A: np.ndarray, B: np.ndarray, C: np.ndarray, n: int, k: int, m: int) -> None:
    """C[:n, :m] = A[:n, :k] @ B[:k, :m]."""
    for i in range(n):
        for j in range(m):
            s = 0.0
            for t in range(k):
                s += A[i, t] * B[t, j]
            C[i, j] = s


@njit(cache=True)
def sandwich(F: np.ndarray, P: np.ndarray, out: np.ndarray, tmp: np.ndarray, n: int) -> None:
    """out = F P F^T for n x n matrices (tmp: n x n scratch)."""
    for i in range(n):
        for j in range(n):
            s = 0.0
            for t in range(n):
                s += F[i, t] * P[t, j]
            tmp[i, j] = s
    for i in range(n):
        for j in range(n):
            s = 0.0
            for t in range(n):
                s += tmp[i, t] * F[j, t]
            out[i, j] = s
