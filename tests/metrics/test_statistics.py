"""The paired bootstrap on synthetic data whose answer is known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shaketable.metrics.statistics import (
    bootstrap_mean,
    compare_pair,
    paired_differences,
    rank_with_ties,
    ranking_text,
)


@pytest.mark.parametrize("method", ["percentile", "bca"])
def test_interval_covers_the_true_mean_at_about_its_level(method):
    # 300 samples of 40 normal differences with mean 0.7: a 90 % interval should hold 0.7 in
    # about 90 % of them (the bootstrap undercovers a little at n = 40).
    rng = np.random.default_rng(1)
    hits = 0
    for i in range(300):
        d = rng.normal(0.7, 2.0, 40)
        iv = bootstrap_mean(d, level=0.90, n_boot=1000, seed=i, method=method)
        hits += iv.low <= 0.7 <= iv.high
    assert 0.83 <= hits / 300 <= 0.96


def test_interval_width_shrinks_like_one_over_root_n():
    rng = np.random.default_rng(2)
    w = [np.mean([(lambda iv: iv.high - iv.low)(bootstrap_mean(rng.normal(0, 1, n), seed=s))
                  for s in range(20)]) for n in (25, 400)]
    assert 3.0 < w[0] / w[1] < 5.0  # sqrt(400 / 25) = 4


def _runs(diff: float, n_seeds: int, records: int = 1, seed: int = 0) -> pd.DataFrame:
    """Two configurations on shared units: B = A + diff + noise, A varying a lot by unit."""
    rng = np.random.default_rng(seed)
    rows = []
    for r in range(records):
        level = rng.uniform(1, 10)  # records differ far more than the configurations
        for s in range(n_seeds):
            base = level + rng.normal(0, 1.0)
            rows.append({"record": f"r{r}", "structure": False, "seed": s, "plant_seed": None,
                         "config": "A", "m": base})
            rows.append({"record": f"r{r}", "structure": False, "seed": s, "plant_seed": None,
                         "config": "B", "m": base + diff + rng.normal(0, 0.05)})
    return pd.DataFrame(rows)


def test_a_known_difference_is_found_with_its_sign():
    cmp = compare_pair(_runs(0.3, 20), "m", "A", "B")
    assert cmp.verdict == "a better"  # A is lower by 0.3
    assert cmp.interval.low <= -0.3 <= cmp.interval.high
    assert cmp.interval.high < 0


def test_zero_difference_is_tied():
    cmp = compare_pair(_runs(0.0, 20), "m", "A", "B")
    assert cmp.verdict == "tied"
    assert cmp.interval.low < 0 < cmp.interval.high


def test_pairing_matters_the_unpaired_spread_would_hide_it():
    # Unit-to-unit spread (sd 1) dwarfs the difference (0.1); pairing removes it.
    runs = _runs(0.1, 10)
    assert compare_pair(runs, "m", "A", "B").verdict == "a better"


def test_records_are_the_resampling_unit():
    cmp = compare_pair(_runs(0.2, 3, records=8), "m", "A", "B")
    assert cmp.interval.clusters == 8 and cmp.interval.n == 24


@pytest.mark.parametrize("seeds", [1, 2])
def test_one_or_two_seeds_give_no_interval(seeds):
    cmp = compare_pair(_runs(0.3, seeds), "m", "A", "B")
    assert cmp.verdict == "n/a"


def test_ranking_groups_ties():
    a = _runs(0.0, 20)
    c = a[a.config == "B"].assign(config="C")
    c["m"] = c["m"] + 1.0
    groups = rank_with_ties(pd.concat([a, c]), "m", ["C", "B", "A"])
    assert len(groups) == 2 and set(groups[0]) == {"A", "B"} and groups[1] == ["C"]
    assert ranking_text(groups).endswith("< C")


def test_few_records_are_strata_many_are_clusters():
    few = compare_pair(_runs(0.2, 6, records=2), "m", "A", "B")
    many = compare_pair(_runs(0.2, 3, records=10), "m", "A", "B")
    assert few.interval.clusters == 12 and many.interval.clusters == 10
    assert few.interval.low <= -0.2 <= few.interval.high


def _merged(rows: pd.DataFrame, metric: str, a: str, b: str) -> pd.DataFrame:
    """The pairs as an inner pandas.merge on the units gives them: the oracle."""
    cols = ["record", "structure", "seed", "plant_seed"]
    left = rows[rows.config == a][[*cols, metric]].fillna({"plant_seed": -1})
    right = rows[rows.config == b][[*cols, metric]].fillna({"plant_seed": -1})
    both = pd.merge(left, right, on=cols, suffixes=("_a", "_b"))
    both["diff"] = both[f"{metric}_a"] - both[f"{metric}_b"]
    return both.reset_index(drop=True)


@pytest.mark.parametrize("seed", range(5))
def test_the_pairs_are_a_merges_on_the_units(seed):
    # Runs missing on either side, nominal (NaN) and drawn plants, a record name missing, a
    # unit run twice, and (from seed 3) seeds missing in a float column: the same pairs,
    # values, dtypes and order as pandas.merge, which matches a missing key to another.
    rng = np.random.default_rng(seed)
    n = 60
    seeds = rng.integers(0, 4, n)
    rows = pd.DataFrame({
        "record": rng.choice(["kobe", "chalfant", None], n, p=[0.45, 0.45, 0.1]),
        "structure": rng.random(n) < 0.5,
        "seed": np.where(rng.random(n) < 0.2, np.nan, seeds) if seed >= 3 else seeds,
        "plant_seed": np.where(rng.random(n) < 0.5, np.nan, rng.integers(100, 102, n)),
        "config": rng.choice(["A", "B", "C"], n), "m": rng.normal(size=n),
        "other": rng.normal(size=n)})
    rows = pd.concat([rows, rows.iloc[:3]], ignore_index=True)  # duplicated units
    for a, b in (("A", "B"), ("B", "A"), ("A", "C"), ("A", "A"), ("A", "nowhere")):
        got = paired_differences(rows, "m", a, b)
        pd.testing.assert_frame_equal(got, _merged(rows, "m", a, b))
        assert len(got) > 0 or b == "nowhere"
