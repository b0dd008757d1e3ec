"""Paired comparisons of configurations with bootstrap confidence intervals.

Two configurations run on the same record, structure, seed and plant draw see the same sensor
noise and the same plant (common random numbers), so their difference on such a unit is paired
and the spread of the noise largely cancels. The mean of the paired differences gets a bootstrap
interval; a configuration pair whose interval covers zero is reported as tied.

When the pairs come from many records (a suite), records are the resampling unit (a one-stage
cluster bootstrap: a record's pairs travel together), because runs of one record are not
independent draws and the suite stands for a population of records; with a few records the
pairs (seeds, plant draws) are resampled within each record, and the interval speaks of those
records only. Intervals are per pair
of configurations at the stated level, without a correction for the number of pairs compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

PAIR_UNITS = ("record", "structure", "seed", "plant_seed")
# Below this many records a record-level bootstrap has too few units to mean anything (two
# records give two distinct resamples); the records are then taken as fixed.
MIN_RECORD_CLUSTERS = 8
# Two units resample to three distinct means only: no interval worth the name. Even at ten the
# bootstrap undercovers a little (it ignores the t-distribution's wider tails).
MIN_UNITS = 3


@dataclass(frozen=True)
class Interval:
    """A bootstrap confidence interval of a mean."""

    estimate: float
    low: float
    high: float
    n: int  # pairs
    clusters: int  # resampling units
    level: float
    method: str

    @property
    def resolved(self) -> bool:
        """A sign can be told: the interval exists and excludes zero."""
        return math.isfinite(self.low) and (self.low > 0 or self.high < 0)

    def as_dict(self) -> dict[str, float | int | str]:
        return {"estimate": self.estimate, "low": self.low, "high": self.high, "n": self.n,
                "clusters": self.clusters, "level": self.level, "method": self.method}


def bootstrap_mean(values: Sequence[float] | np.ndarray, clusters: Sequence | None = None, *,
                   strata: Sequence | None = None, level: float = 0.95, n_boot: int = 4000,
                   seed: int = 0, method: str = "bca") -> Interval:
    """Interval of the mean of ``values``.

    Resampling units are the ``clusters`` (a cluster's values travel together) or, by default,
    each value; with ``strata`` the units are resampled within each stratum, keeping its size
    (inference conditional on the strata, e.g. on a handful of fixed records). ``method`` is
    "percentile" or "bca" (bias-corrected and accelerated, Efron 1987, the acceleration from
    the leave-one-unit-out jackknife). Fewer than MIN_UNITS units give no interval (NaN
    bounds).
    """
    if method not in ("percentile", "bca"):
        raise ValueError(f"method {method!r}: expected 'percentile' or 'bca'")
    x = np.asarray(values, dtype=float)
    keep = np.isfinite(x)
    x = x[keep]
    ids = np.arange(x.size) if clusters is None else np.asarray(clusters, dtype=object)[keep]
    _, unit = np.unique(ids.astype(str), return_inverse=True)
    k = int(unit.max()) + 1 if x.size else 0
    sums = np.bincount(unit, weights=x, minlength=k)
    counts = np.bincount(unit, minlength=k).astype(float)
    estimate = float(x.mean()) if x.size else math.nan
    if k < MIN_UNITS:
        return Interval(estimate, math.nan, math.nan, int(x.size), k, level, method)
    rng = np.random.default_rng(seed)
    if strata is None:
        groups = [np.arange(k)]
    else:
        st = np.asarray(strata, dtype=object)[keep].astype(str)
        unit_stratum = np.empty(k, dtype=object)
        unit_stratum[unit] = st
        groups = [np.flatnonzero(unit_stratum == g) for g in np.unique(unit_stratum)]
    tot_s = np.zeros(n_boot)
    tot_n = np.zeros(n_boot)
    for g in groups:
        pick = g[rng.integers(0, g.size, size=(n_boot, g.size))]
        tot_s += sums[pick].sum(axis=1)
        tot_n += counts[pick].sum(axis=1)
    boot = tot_s / tot_n
    alpha = (1.0 - level) / 2.0
    if np.ptp(boot) == 0.0:  # every resample equal: no spread to speak of
        return Interval(estimate, float(boot[0]), float(boot[0]), int(x.size), k, level, method)
    if method == "percentile":
        lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
        return Interval(estimate, float(lo), float(hi), int(x.size), k, level, method)
    # BCa: bias from the share of resamples below the estimate, acceleration from the jackknife.
    share = (np.sum(boot < estimate) + 0.5 * np.sum(boot == estimate)) / n_boot
    z0 = norm.ppf(np.clip(share, 1.0 / n_boot, 1.0 - 1.0 / n_boot))
    jack = (sums.sum() - sums) / (counts.sum() - counts)
    d = jack.mean() - jack
    den = 6.0 * np.sum(d**2) ** 1.5
    acc = float(np.sum(d**3) / den) if den > 0 else 0.0
    qs = []
    for z in (norm.ppf(alpha), norm.ppf(1.0 - alpha)):
        qs.append(float(norm.cdf(z0 + (z0 + z) / (1.0 - acc * (z0 + z)))))
    lo, hi = np.quantile(boot, qs)
    return Interval(estimate, float(lo), float(hi), int(x.size), k, level, method)


def resampling(records: np.ndarray) -> dict[str, np.ndarray | None]:
    """How to resample runs of these records: as whole records when there are enough of them
    to stand for a population of records, else the runs within each (fixed) record."""
    n = len(set(records.tolist()))
    if n >= MIN_RECORD_CLUSTERS:
        return {"clusters": records, "strata": None}
    return {"clusters": None, "strata": records if n > 1 else None}


@dataclass(frozen=True)
class PairComparison:
    """``a`` against ``b`` on one metric: the interval of mean(a - b) over paired units."""

    a: str
    b: str
    metric: str
    interval: Interval
    lower_is_better: bool = True

    @property
    def verdict(self) -> str:
        """"a better", "b better", "tied" (interval covers zero) or "n/a" (no interval)."""
        iv = self.interval
        if not math.isfinite(iv.low):
            return "n/a"
        if not iv.resolved:
            return "tied"
        a_lower = iv.high < 0
        return "a better" if a_lower == self.lower_is_better else "b better"

    def as_dict(self) -> dict[str, object]:
        return {"a": self.a, "b": self.b, "metric": self.metric, "verdict": self.verdict,
                **{f"diff_{k}": v for k, v in self.interval.as_dict().items()}}


def paired_differences(rows, metric: str, a: str, b: str, *, config_col: str = "config",
                       units: Sequence[str] = PAIR_UNITS):
    """A frame of the units both ``a`` and ``b`` ran, with ``diff`` = a - b and the record.

    ``rows`` is a pandas DataFrame with one row per run; units missing from either side (a
    failed run) are left out, never imputed. The pairs are those of an inner ``pandas.merge``
    on the units, in its order (each run of ``a`` in turn, with its matches in ``b``), matched
    here by a dictionary: a report pairs hundreds of times, and a merge costs milliseconds.
    """
    import pandas as pd

    cols = [u for u in units if u in rows.columns]
    config = rows[config_col].to_numpy()
    in_a, in_b = np.flatnonzero(config == a), np.flatnonzero(config == b)
    # NaN plant seeds (the nominal plant) must still match each other.
    keys = {c: (rows[c].fillna(-1) if c == "plant_seed" else rows[c]).array for c in cols}
    matches: dict[tuple, list[int]] = {}
    for pos, unit in zip(in_b.tolist(), _units(keys, in_b), strict=True):
        matches.setdefault(unit, []).append(pos)
    left, right = [], []
    for pos, unit in zip(in_a.tolist(), _units(keys, in_a), strict=True):
        for other in matches.get(unit, ()):
            left.append(pos)
            right.append(other)
    li, ri = np.asarray(left, dtype=np.intp), np.asarray(right, dtype=np.intp)
    values = rows[metric].array
    both = pd.DataFrame({**{c: k[li] for c, k in keys.items()},
                         f"{metric}_a": values[li], f"{metric}_b": values[ri]})
    both["diff"] = both[f"{metric}_a"] - both[f"{metric}_b"]
    return both


_NAN = object()  # a missing unit value: equal to another missing one, as in a merge's keys


def _units(keys: dict, positions: np.ndarray) -> list[tuple]:
    """The unit of each row at ``positions``: a tuple of its values of ``keys``' columns."""
    if not keys:
        return [()] * len(positions)
    columns = [[_NAN if v != v else v for v in k[positions].tolist()] for k in keys.values()]
    return list(zip(*columns, strict=True))


def compare_pair(rows, metric: str, a: str, b: str, *, level: float = 0.95, seed: int = 0,
                 method: str = "bca", lower_is_better: bool = True,
                 config_col: str = "config") -> PairComparison:
    """The paired comparison of ``a`` and ``b``; records are the clusters when there are many."""
    both = paired_differences(rows, metric, a, b, config_col=config_col)
    how = resampling(both["record"].to_numpy()) if "record" in both.columns else {}
    iv = bootstrap_mean(both["diff"].to_numpy(), **how, level=level, seed=seed, method=method)
    return PairComparison(a, b, metric, iv, lower_is_better)


def rank_with_ties(rows, metric: str, configs: Sequence[str], **kw) -> list[list[str]]:
    """``configs`` best first, in groups: neighbours whose paired interval covers zero share one.

    Ties are judged between neighbours in the order of the means, so a group can hold two
    configurations that differ from each other but not from the one between them.
    """
    means = {c: float(rows.loc[rows[kw.get("config_col", "config")] == c, metric].mean())
             for c in configs}
    order = sorted((c for c in configs if math.isfinite(means[c])), key=means.__getitem__)
    lower = kw.get("lower_is_better", True)
    if not lower:
        order.reverse()
    groups: list[list[str]] = []
    for c in order:
        if groups and compare_pair(rows, metric, groups[-1][-1], c, **kw).verdict in (
                "tied", "n/a"):
            groups[-1].append(c)
        else:
            groups.append([c])
    return groups


def ranking_text(groups: list[list[str]]) -> str:
    """"A < B ~ C": "<" a resolved step, "~" tied (interval covers zero)."""
    return " < ".join(" ~ ".join(g) for g in groups)
