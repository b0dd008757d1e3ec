"""How a report writes a number: a fixed count of significant figures, never exponent notation,
and no ratio to a value that is zero within the noise."""

from __future__ import annotations

import math
from typing import Any

SIGNIFICANT = 3
# Below this magnitude a value with a natural unit (mm, um, %, N m) is printed as "<0.001": the
# reports' figures are errors and commands, and a thousandth of their unit is below every
# sensor's resolution (the linear encoder's 1 um is 0.001 mm).
SMALLEST = 1e-3
# A reference whose magnitude is below this share of its own scale is zero within the noise
# (-60 dB): a change relative to it means nothing and is printed as n/a.
NEAR_ZERO = 1e-3


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def fmt(v: Any, sig: int = SIGNIFICANT) -> str:
    """``v`` with ``sig`` significant figures in fixed-point notation ("n/a" when missing).

    >>> fmt(0.000123), fmt(1234.5), fmt(0.0425)
    ('<0.001', '1234', '0.0425')
    """
    if not _finite(v):
        return "n/a"
    if v == 0:
        return "0"
    if abs(v) < SMALLEST:
        return "<0.001" if v > 0 else ">-0.001"
    decimals = max(0, sig - 1 - math.floor(math.log10(abs(v))))
    return f"{v:.{decimals}f}"


def fmt_sd(v: Any, sd: Any, sig: int = SIGNIFICANT) -> str:
    """Mean ± standard deviation, the spread to the mean's last decimal; a spread below
    rounding (identical runs, e.g. a controller that ignores the noisy sensor) is no spread."""
    s = fmt(v, sig)
    if not (_finite(v) and _finite(sd)) or sd <= 1e-9 * abs(v) or s.startswith(("<", ">")):
        return s
    decimals = len(s.split(".")[1]) if "." in s else 0
    if round(sd, decimals):
        return f"{s} ± {sd:.{decimals}f}"
    return f"{s} ± <{10.0 ** -decimals:.{decimals}f}"


def fmt_interval(estimate: Any, low: Any, high: Any, sig: int = SIGNIFICANT) -> str:
    """"estimate [low, high]", the bounds to the estimate's last decimal."""
    s = fmt(estimate, sig)
    if not (_finite(low) and _finite(high)):
        return f"{s} [n/a]"
    if s.startswith(("<", ">")) or s == "0":
        return f"{s} [{fmt(low, sig)}, {fmt(high, sig)}]"
    decimals = len(s.split(".")[1]) if "." in s else 0
    return f"{s} [{low:.{decimals}f}, {high:.{decimals}f}]"


def fmt_signed(v: Any, decimals: int = 0) -> str:
    """A difference with its sign, fixed-point ("n/a" when missing)."""
    return f"{v:+.{decimals}f}" if _finite(v) else "n/a"


def relative_pct(value: Any, reference: Any, scale: Any = None) -> float | None:
    """100 x value / reference, or None when the reference is zero within the noise: below
    NEAR_ZERO of ``scale`` (the quantity's own magnitude, by default the reference itself)."""
    if not (_finite(value) and _finite(reference)) or reference == 0:
        return None
    s = abs(scale) if _finite(scale) else abs(reference)
    if abs(reference) < NEAR_ZERO * s:
        return None
    return 100.0 * value / reference


def typical_scale(values) -> float:
    """The magnitude a quantity has over its runs: the median of their absolute values (a run a
    limit switch stopped, thousands of times worse, does not set it)."""
    import numpy as np

    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else math.nan


def is_near_zero(value: Any, scale: Any) -> bool:
    """``value`` is zero within the noise of a quantity of magnitude ``scale``."""
    return _finite(value) and _finite(scale) and abs(value) < NEAR_ZERO * abs(scale)


def window_text(window_s: Any) -> str:
    """A window of run time as the report writes it: ``(10.0, 15.0)`` -> "10-15 s"."""
    lo, hi = (float(v) for v in window_s)
    return f"{lo:g}-{hi:g} s"
