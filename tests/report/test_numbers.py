"""How the reports write numbers and judge the paper's claims, on constructed data."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from shaketable.report.matrix import TRACKING_CLAIMS, claim_cell, relative_difference
from shaketable.report.numbers import fmt, fmt_interval, fmt_sd, relative_pct


@pytest.mark.parametrize("v", [*(s * 10.0 ** e for e in range(-30, 13) for s in (1.0, -3.7)),
                               0.0, 0.000999, 999.5, 1234.5])
def test_fmt_never_writes_an_exponent(v):
    s = fmt(v)
    assert "e" not in s.lower(), s
    if abs(v) >= 1e-3:
        # three significant figures (more only left of the point)
        assert float(s) == pytest.approx(v, rel=5e-3)


def test_fmt_keeps_the_significant_figures_and_the_spread_the_mean_has():
    assert fmt(0.0425) == "0.0425" and fmt(8.97) == "8.97" and fmt(19.8) == "19.8"
    assert fmt(0.000123) == "<0.001" and fmt(None) == "n/a" and fmt(float("nan")) == "n/a"
    assert fmt_sd(8.97, 0.6) == "8.97 ± 0.60" and fmt_sd(19.8, 0.7) == "19.8 ± 0.7"
    assert fmt_sd(1.0, 0.0) == "1.00" and fmt_sd(1.0, 0.001) == "1.00 ± <0.01"
    assert fmt_interval(10.02, 9.951, 10.2) == "10.0 [10.0, 10.2]"
    assert fmt_interval(3.5, float("nan"), float("nan")) == "3.50 [n/a]"


def test_no_ratio_to_a_value_zero_within_the_noise():
    assert relative_pct(-0.5, 2.0) == pytest.approx(-25.0)
    # the SMC's part above 25 Hz of 1e-9 N m in a 3 N m command: no ratio
    assert relative_pct(0.03, 1e-9, 3.0) is None
    assert relative_pct(0.03, 0.01, 3.0) == pytest.approx(300.0)
    assert relative_pct(1.0, 0.0) is None and relative_pct(None, 1.0) is None


def _runs(seeds: int, prop_disp: float, noise: float = 0.05) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    rows = []
    for seed in range(seeds):
        common = rng.standard_normal()
        for name, d in (("PID", 10.0), ("FSMC+AUKF", prop_disp)):
            rows.append({"record": "kobe", "structure": False, "seed": seed, "config": name,
                         "rmse_displacement_mm": d * (1 + noise * common)
                         + noise * rng.standard_normal(),
                         "spectrum_within_tolerance_pct": 50.0 + (d < 10) * 20.0
                         + rng.standard_normal()})
    return pd.DataFrame(rows)


def test_a_cell_agrees_differs_or_is_not_resolved():
    disp, psa = TRACKING_CLAIMS[0], TRACKING_CLAIMS[4]
    assert claim_cell(_runs(8, 4.0), disp, "FSMC+AUKF", "PID").state == "agree"
    assert claim_cell(_runs(8, 14.0), disp, "FSMC+AUKF", "PID").state == "differ"
    two = claim_cell(_runs(2, 4.0), disp, "FSMC+AUKF", "PID")
    assert two.state == "unresolved" and "no interval (2 pairs)" in two.figure
    # a share of ordinates (higher is better) is told in percentage points
    cell = claim_cell(_runs(8, 4.0), psa, "FSMC+AUKF", "PID")
    assert cell.state == "agree" and cell.figure.startswith("+2") and " pp [" in cell.figure
    assert claim_cell(_runs(8, 4.0), disp, "FSMC+AUKF", "TVC").state == "absent"


def test_the_relative_difference_is_the_paired_mean_over_the_baselines_mean():
    runs = _runs(10, 4.0)
    d = relative_difference(runs, TRACKING_CLAIMS[0], "FSMC+AUKF", "PID")
    a = runs[runs["config"] == "FSMC+AUKF"]["rmse_displacement_mm"].to_numpy()
    b = runs[runs["config"] == "PID"]["rmse_displacement_mm"].to_numpy()
    assert d.estimate == pytest.approx(100 * np.mean(a - b) / np.mean(b))
    assert d.low < d.estimate < d.high and d.pairs == 10


def test_chattering_reduction_of_a_part_below_the_noise_is_none():
    from shaketable.report.compare_rows import chattering_summary

    def row(cfg, rms, hf):
        return {"motion": "kobe", "structure": False, "config": cfg,
                "chattering_rms_10_15s": rms, "chattering_rms_10_15s_std": 0.0,
                "chattering_hf_rms_10_15s": hf, "chattering_hf_rms_10_15s_std": 0.0,
                "command_hf_power_pct": 0.0}

    chat = chattering_summary([row("SMC+AUKF", 3.0, 1e-9), row("FSMC+AUKF", 1.0, 0.03)],
                              "kobe", ["SMC+AUKF"], "FSMC+AUKF")
    assert chat["reduction_pct"] == pytest.approx(100 * (1 - 1 / 3))
    assert chat["hf_reduction_pct"] is None
    chat = chattering_summary([row("SMC+AUKF", 3.0, 0.3), row("FSMC+AUKF", 1.0, 0.03)],
                              "kobe", ["SMC+AUKF"], "FSMC+AUKF")
    assert chat["hf_reduction_pct"] == pytest.approx(90.0)


def test_the_cost_claim_is_a_ratio_of_the_papers_order():
    from shaketable.report.matrix import cost_cell

    near = cost_cell({"PID": 0.10, "FSMC+AUKF": 0.21}, "FSMC+AUKF", "PID", 0.19 / 0.12)
    assert near.state == "agree" and near.figure == "x2.1 (paper x1.6)"
    # a filter costing hundreds of times the PID's step is no modest overhead
    far = cost_cell({"PID": 0.01, "FSMC+AUKF": 4.58}, "FSMC+AUKF", "PID", 0.19 / 0.12)
    assert far.state == "differ" and far.figure.startswith("x458 ")
    assert cost_cell({"PID": 0.1}, "FSMC+AUKF", "PID", 1.6).state == "absent"


def test_a_run_stopped_by_a_limit_switch_does_not_make_the_baseline_zero():
    # one run thousands of times worse (a safety stop) beside PID's 11 %: a ratio still exists
    runs = _runs(8, 4.0)
    key = TRACKING_CLAIMS[0].key
    worst = runs.index[runs["config"] == "FSMC+AUKF"][0]
    runs.loc[worst, key] = 15000.0
    d = relative_difference(runs, TRACKING_CLAIMS[0], "FSMC+AUKF", "PID")
    assert d.estimate is not None and d.estimate > 0
