"""Chi-square quantiles on the standard library: the consistency bands and the fault detector's
thresholds without ``scipy.stats`` (whose import costs more than a warm run's loop).

The chi-square distribution with k degrees of freedom is the gamma distribution of shape
a = k/2 and scale 2: its lower and upper tails are the regularised incomplete gamma functions
P(a, x/2) and Q(a, x/2). Each is computed in the region where it converges fast and loses
nothing (the series of P below x = a + 1, the continued fraction of Q above; Numerical Recipes,
3rd ed., sections 6.2 and 6.2.1), and a quantile is found by Halley's iteration on the smaller
tail, so that a tail probability far from 1/2 keeps its relative precision. SciPy
(``chi2.ppf``, ``chi2.isf``) is the oracle: the two agree to 2e-14 relative up to 1e5 degrees
of freedom (tests/metrics/test_chi_square.py). Beyond a million, in the far tails (p = 1e-6),
SciPy 1.17's incomplete gamma drifts (0.3 % in P at a = 3.6e6 against a 30-digit sum of the
same series) and the two part; the consistency bands use the central 95 %, where they agree.
"""

from __future__ import annotations

import math

_EPS = 1e-16
_TINY = 1e-300


# Stirling's series of ln Gamma(a) - ((a - 1/2) ln a - a + ln(2 pi)/2): B_2k / (2k (2k - 1))
_STIRLING = (1 / 12, -1 / 360, 1 / 1260, -1 / 1680, 1 / 1188, -691 / 360360, 1 / 156,
             -3617 / 122400)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _log1pmx(t: float) -> float:
    """ln(1 + t) - t without the cancellation near t = 0."""
    if abs(t) >= 0.25:
        return math.log1p(t) - t
    total, power, k = 0.0, t * t, 2
    while True:
        term = power / k
        total += -term if k % 2 == 0 else term
        if abs(term) <= 1e-17 * abs(total):
            return total
        power *= t
        k += 1


def _log_prefactor(a: float, x: float) -> float:
    """ln(x^a e^-x / Gamma(a)). For large a its three terms are each about a ln a and cancel
    to ln sqrt(a): written as a (ln(1 + t) - t) + ln sqrt(a / 2 pi) - Stirling's remainder,
    t = x/a - 1, the rounding is that of the small result, not of the large terms."""
    if a < 10.0:
        return a * math.log(x) - x - math.lgamma(a)
    inv, inv2 = 1.0 / a, 1.0 / (a * a)
    remainder, power = 0.0, inv
    for c in _STIRLING:
        remainder += c * power
        power *= inv2
    return a * _log1pmx((x - a) / a) + 0.5 * math.log(a) - _HALF_LOG_2PI - remainder


def _lower_series(a: float, x: float) -> float:
    """P(a, x) by its series, for x < a + 1."""
    term = total = 1.0 / a
    ap = a
    for _ in range(100000):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * _EPS:
            break
    return total * math.exp(_log_prefactor(a, x))


def _upper_fraction(a: float, x: float) -> float:
    """Q(a, x) by its continued fraction (modified Lentz), for x >= a + 1."""
    b = x + 1.0 - a
    c = 1.0 / _TINY
    d = 1.0 / b
    h = d
    for i in range(1, 100000):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = _TINY if abs(d) < _TINY else d
        c = b + an / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < _EPS:
            break
    return math.exp(_log_prefactor(a, x)) * h


def _tail(a: float, x: float, upper: bool) -> float:
    """Q(a, x) if ``upper`` else P(a, x)."""
    if x <= 0.0:
        return 1.0 if upper else 0.0
    if x < a + 1.0:
        p = _lower_series(a, x)
        return 1.0 - p if upper else p
    q = _upper_fraction(a, x)
    return q if upper else 1.0 - q


def _gamma_quantile(a: float, prob: float, upper: bool) -> float:
    """x with Q(a, x) = prob if ``upper``, else P(a, x) = prob (0 < prob < 1)."""
    if prob > 0.5:  # the other tail: 1 - prob is exact for prob in [0.5, 1]
        prob, upper = 1.0 - prob, not upper
    # a start from the Wilson-Hilferty cube-root normal approximation (NR's invgammp)
    lower_p = 1.0 - prob if upper else prob
    pp = lower_p if lower_p < 0.5 else 1.0 - lower_p
    t = math.sqrt(-2.0 * math.log(pp))
    z = (2.30753 + t * 0.27061) / (1.0 + t * (0.99229 + t * 0.04481)) - t
    z = -z if lower_p >= 0.5 else z
    if a > 1.0:
        x = max(1e-3 * a, a * (1.0 - 1.0 / (9.0 * a) + z / (3.0 * math.sqrt(a))) ** 3)
    else:
        t = 1.0 - a * (0.253 + a * 0.12)
        x = (lower_p / t) ** (1.0 / a) if lower_p < t else 1.0 - math.log1p(-(lower_p - t)
                                                                          / (1.0 - t))
    for _ in range(100):
        f = _tail(a, x, upper) - prob
        dens = math.exp(_log_prefactor(a, x)) / x  # dP/dx
        if dens == 0.0:
            break
        u = (-f if upper else f) / dens
        # Halley: the density's log-derivative (a - 1)/x - 1
        step = u / (1.0 - 0.5 * min(1.0, u * ((a - 1.0) / x - 1.0)))
        new = x - step
        if new <= 0.0:
            new = 0.5 * x
        if abs(new - x) <= 4 * _EPS * x:
            return new
        x = new
    return x


def _check(prob: float, dof: float, name: str) -> None:
    if not 0.0 < prob < 1.0:
        raise ValueError(f"{name} = {prob!r}: expected a probability in (0, 1)")
    if not dof > 0.0:
        raise ValueError(f"dof = {dof!r}: expected a positive number of degrees of freedom")


def chi2_ppf(q: float, dof: float) -> float:
    """x with P(chi2(dof) <= x) = q (``scipy.stats.chi2.ppf(q, dof)``)."""
    _check(q, dof, "q")
    return 2.0 * _gamma_quantile(0.5 * dof, q, upper=False)


def chi2_isf(p: float, dof: float) -> float:
    """x with P(chi2(dof) > x) = p (``scipy.stats.chi2.isf(p, dof)``)."""
    _check(p, dof, "p")
    return 2.0 * _gamma_quantile(0.5 * dof, p, upper=True)
