"""Tracking metrics: the paper's RMSE, normalised RMSE and peak error."""

from __future__ import annotations

import numpy as np


def rmse(achieved: np.ndarray, reference: np.ndarray) -> float:
    """Err_RMS = sqrt(1/N sum (x[i] - x_ref[i])^2), the paper's formula (Section III)."""
    a = np.asarray(achieved, dtype=float)
    r = np.asarray(reference, dtype=float)
    if a.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean((a - r) ** 2)))


def nrmse_pct(achieved: np.ndarray, reference: np.ndarray) -> float:
    """RMSE as a percentage of the reference's peak absolute value."""
    peak = float(np.max(np.abs(reference))) if np.size(reference) else 0.0
    return 100.0 * rmse(achieved, reference) / peak if peak > 0 else float("nan")


def peak_error(achieved: np.ndarray, reference: np.ndarray) -> float:
    """Largest absolute tracking error."""
    if np.size(achieved) == 0:
        return float("nan")
    return float(np.max(np.abs(np.asarray(achieved) - np.asarray(reference))))
