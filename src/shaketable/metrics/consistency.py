"""Filter consistency: NEES and NIS against chi-square bounds (Bar-Shalom, Li, Kirubarajan,
"Estimation with Applications to Tracking and Navigation", 2001, section 5.4).

A consistent filter's NEES e^T P^-1 e (e the estimation error, known on the twin) is
chi-square with n degrees of freedom (n states), and its NIS nu^2 / S (nu the innovation) is
chi-square with 1 degree of freedom per channel. Two figures each:

- the **mean** over N samples, whose two-sided 95 % band is chi2.ppf([0.025, 0.975], N dof) / N.
  The band assumes independent samples. Estimation errors at 1 kHz are strongly correlated, so
  the NEES mean is taken over samples ``NEES_STRIDE`` = 100 ms apart; a consistent filter's
  innovations are white, so the NIS mean takes every sample (on a real table they are not white,
  and a NIS outside its band says so);
- the **share of samples inside the per-sample 95 % band** chi2.ppf([0.025, 0.975], dof), which
  a consistent filter keeps near 95 %.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shaketable.metrics.chi_square import chi2_ppf


def chi2_mean_band(dof: int, samples: int, level: float = 0.95) -> tuple[float, float]:
    """The two-sided ``level`` band of the mean of ``samples`` independent chi2(dof) values."""
    if samples < 1:
        return float("nan"), float("nan")
    a = (1.0 - level) / 2.0
    k = dof * samples
    return chi2_ppf(a, k) / samples, chi2_ppf(1.0 - a, k) / samples


def consistency_stats(values: np.ndarray, dof: int, stride: int = 1, skip: int = 0,
                      level: float = 0.95) -> dict[str, float]:
    """Mean of the finite ``values`` (every ``stride``-th after ``skip``), its chi-square band,
    and the share of all finite values (after ``skip``) inside the per-sample band."""
    v = np.asarray(values, dtype=float)[skip:]
    v = v[np.isfinite(v)]
    thin = v[::max(1, stride)]
    n = int(thin.size)
    lo, hi = chi2_mean_band(dof, n, level)
    a = (1.0 - level) / 2.0
    plo, phi = chi2_ppf(a, dof), chi2_ppf(1.0 - a, dof)
    inside = float(np.mean((v >= plo) & (v <= phi)) * 100.0) if v.size else float("nan")
    return {"mean": float(np.mean(thin)) if n else float("nan"), "samples": n,
            "mean_lo95": lo, "mean_hi95": hi, "inside_band_pct": inside}


NEES_STRIDE = 100  # 100 ms at 1 kHz
NIS_STRIDE = 1  # every sample: the innovations of a consistent filter are white


def run_consistency(signals: dict[str, np.ndarray], nees_dof: int, skip: int = 1000
                    ) -> dict[str, Any]:
    """NEES and NIS figures of a run's log (signals "nees", "nis_enc", "nis_cam", "nis_acc");
    the first ``skip`` steps (1 s, the filters' start from P0) are left out."""
    out: dict[str, Any] = {}
    if "nees" not in signals:
        return out
    ne = consistency_stats(signals["nees"], nees_dof, NEES_STRIDE, skip)
    out.update({"nees_dof": nees_dof, "nees_mean": ne["mean"], "nees_samples": ne["samples"],
                "nees_mean_lo95": ne["mean_lo95"], "nees_mean_hi95": ne["mean_hi95"],
                "nees_inside_band_pct": ne["inside_band_pct"]})
    stats = []
    for name in ("nis_enc", "nis_cam", "nis_acc"):
        stats.append(consistency_stats(signals[name], 1, NIS_STRIDE, skip))
    for key in ("mean", "samples", "mean_lo95", "mean_hi95", "inside_band_pct"):
        out[f"nis_{key}"] = [s[key] for s in stats]
    return out
