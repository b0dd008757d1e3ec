"""Chi-square quantiles on the standard library against SciPy's ``chi2.ppf`` and ``chi2.isf``,
and against the distribution's own properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.special import gammainc, gammaincc
from scipy.stats import chi2

from shaketable.metrics.chi_square import chi2_isf, chi2_ppf

PROBS = [1e-12, 1e-8, 1e-6, 1e-4, 1e-3, 0.01, 0.025, 0.05, 0.3, 0.5, 0.7, 0.95, 0.975, 0.99,
         0.999, 1 - 1e-6]
# fractional (a shape below 1), the per-sample bands (1, 4), the detector's windows (up to
# 64), the bands of long runs' means (thousands to 1e5 samples)
DOFS = [0.3, 0.5, 1, 2, 3, 4, 5, 6, 7, 10, 19, 20, 21, 30, 50, 64, 100, 440, 1760, 4000,
        40_000, 100_000]


@pytest.mark.parametrize("dof", DOFS)
def test_quantiles_agree_with_scipy(dof: float) -> None:
    for p in PROBS:
        assert chi2_ppf(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=2e-14, abs=0.0)
        assert chi2_isf(p, dof) == pytest.approx(chi2.isf(p, dof), rel=2e-14, abs=0.0)


def test_a_long_runs_band_agrees_with_scipy() -> None:
    # the NIS mean of a 2-hour run at 1 kHz: 7.2 million samples, one degree of freedom each
    for p in (0.025, 0.975):
        assert chi2_ppf(p, 7.2e6) == pytest.approx(chi2.ppf(p, 7.2e6), rel=2e-14, abs=0.0)


@pytest.mark.parametrize("dof", [1, 4, 50, 1760])
def test_a_quantile_inverts_the_distribution(dof: float) -> None:
    for p in (1e-6, 0.025, 0.5, 0.975):
        assert gammainc(dof / 2, chi2_ppf(p, dof) / 2) == pytest.approx(p, rel=1e-13)
        assert gammaincc(dof / 2, chi2_isf(p, dof) / 2) == pytest.approx(p, rel=1e-13)


def test_known_values() -> None:
    # chi2(2) is exponential with mean 2: its q-quantile is -2 ln(1 - q)
    for q in (0.01, 0.5, 0.95):
        assert chi2_ppf(q, 2) == pytest.approx(-2.0 * math.log1p(-q), rel=1e-15)
    # chi2(1) is a squared standard normal: 1.959963984540054 ** 2 at 95 %
    assert chi2_ppf(0.95, 1) == pytest.approx(1.959963984540054**2, rel=1e-14)


def test_quantiles_increase_with_probability() -> None:
    qs = np.linspace(0.001, 0.999, 200)
    for dof in (1, 4, 50):
        x = [chi2_ppf(float(q), dof) for q in qs]
        assert np.all(np.diff(x) > 0)


@pytest.mark.parametrize(("p", "dof", "match"), [(0.0, 1, "probability"), (1.0, 1, "probability"),
                                                 (float("nan"), 1, "probability"),
                                                 (0.5, 0, "degrees of freedom"),
                                                 (0.5, -2, "degrees of freedom")])
def test_bad_arguments_are_refused(p: float, dof: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        chi2_ppf(p, dof)
    with pytest.raises(ValueError, match=match):
        chi2_isf(p, dof)
