"""The filter-consistency line of a run's report: NEES and NIS means against their 95 % bands
(docs/estimation.md, "NEES and NIS"), each with its verdict in words."""

from __future__ import annotations

import math
from typing import Any


def verdict(mean: float, lo: float, hi: float) -> str:
    """'consistent' inside the 95 % band of the mean, else 'inconsistent' and which way.

    Above the band the errors are larger than the filter's covariance says (over-confident),
    below it smaller (pessimistic); a mean without samples (NaN) has no verdict.
    """
    if not all(math.isfinite(v) for v in (mean, lo, hi)):
        return "n/a"
    if mean > hi:
        return "inconsistent, over-confident"
    if mean < lo:
        return "inconsistent, pessimistic"
    return "consistent"


def consistency_line(s: dict[str, Any]) -> str:
    """'NEES 1.84e+03 (4 states; 95 % band [3.53, 4.5]): inconsistent, ...', then one
    'NIS CHANNEL ...' line per sensor."""
    nees = (f"NEES {s['nees_mean']:.3g} (4 states; 95 % band [{s['nees_mean_lo95']:.3g}, "
            f"{s['nees_mean_hi95']:.3g}]): "
            f"{verdict(s['nees_mean'], s['nees_mean_lo95'], s['nees_mean_hi95'])}")
    # one line per channel: each fits 80 columns, so a log keeps it whole
    nis = [f"NIS {channel} {m:.3g} (95 % band [{lo:.3g}, {hi:.3g}]): {verdict(m, lo, hi)}"
           for channel, m, lo, hi in zip(("encoder", "camera", "accelerometer"),
                                         s["nis_mean"], s["nis_mean_lo95"], s["nis_mean_hi95"],
                                         strict=True)]
    return "\n".join([nees, *nis])
