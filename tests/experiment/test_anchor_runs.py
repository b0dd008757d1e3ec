"""The anchors in the closed loop on the twin: what the paper's law as written does there, and
the NEES / NIS figures every filter run now carries (docs/estimation.md, "Anchors")."""

from __future__ import annotations

import math

import pytest

from shaketable.output.summary import estimation_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate


@pytest.fixture(scope="module")
def kobe3():
    cfg = load_config()
    return cfg, prepare_reference("kobe", cfg, duration_s=3.0)


PAIRS = [("aekf-paper", "aekf"), ("aukf-paper", "aukf")]


@pytest.mark.parametrize(("paper", "stabilised"), PAIRS)
@pytest.mark.slow
def test_paper_law_as_written_loses_the_table_where_the_stabilised_law_does_not(
        kobe3, paper, stabilised):
    """Seeded and deterministic: FSMC on the realistic twin, Kobe, both filters started from the
    sensors' true R and the default Q (``shaketable run``'s start). The raw-gradient recursion
    of eqs. 60-63 drives R_accel and Q onto their ceilings within a fraction of a second, the
    estimate leaves the table and the limit switch stops the run; the stabilised law runs the
    3 s."""
    cfg, prep = kobe3
    # the paper's scheme whole: the filter's load estimate fed forward as well
    bad = simulate(prep.reference, cfg, controller="fsmc", estimator=paper, seed=0,
                   load_feedback="filter")
    good = simulate(prep.reference, cfg, controller="fsmc", estimator=stabilised, seed=0,
                    load_feedback="filter")
    assert "limit switch" in (bad.meta["safety_stop"] or ""), bad.meta["safety_stop"]
    assert bad.steps < 1000
    assert not good.meta["safety_stop"]
    assert good.steps == good.meta["steps_planned"]


@pytest.mark.parametrize(("paper", "stabilised"), PAIRS)
def test_paper_law_pins_r_accel_at_its_ceiling_from_the_scenario_start(kobe3, paper,
                                                                      stabilised):
    """From the comparison's start (R x 10, Q / 10) the run completes, but R_accel reaches its
    ceiling (1e4 x r0: the accelerometer as good as switched off) within 0.5 s and stays there
    most of the time after (84-94 % of the steps with seeds 0-2 for both laws: the share moves
    by several points with the last bit of rounding, as the scheme's other figures do, hence
    three quarters);
    the stabilised law never touches it (its R_accel does rise tens to thousands of times the
    sensor's noise in strong motion on this twin: docs/estimation.md, "Identifiability")."""
    cfg, prep = kobe3
    init = {"r0_factor": 10.0, "q0_factor": 0.1}
    bad = simulate(prep.reference, cfg, controller="fsmc", estimator=paper, seed=0,
                   estimator_init=init, load_feedback="filter")
    good = simulate(prep.reference, cfg, controller="fsmc", estimator=stabilised, seed=0,
                    estimator_init=init, load_feedback="filter")
    r_true = bad.meta["true_R"][2]
    ceiling = 1e4 * 10.0 * r_true
    at_ceiling = bad["r_acc"] >= 0.999 * ceiling
    assert at_ceiling[:500].any()
    assert at_ceiling[500:].mean() > 0.75, at_ceiling[500:].mean()
    assert (good["r_acc"] < 0.5 * ceiling).all()


@pytest.mark.parametrize("estimator", ["sage-husa", "vb-akf"])
def test_filter_runs_carry_nees_and_nis_with_their_bands(kobe3, estimator):
    cfg, prep = kobe3
    r = simulate(prep.reference, cfg, controller="fsmc", estimator=estimator, twin="ideal")
    m = estimation_metrics(r)
    assert m["nees_dof"] == 4
    n = r.steps - 1000  # the first second is left out
    assert math.isfinite(m["nees_mean"]) and m["nees_samples"] == len(range(0, n, 100))
    assert m["nees_mean_lo95"] < 4.0 < m["nees_mean_hi95"]
    assert len(m["nis_mean"]) == 3 and all(math.isfinite(v) for v in m["nis_mean"])
    assert m["nis_samples"][0] == n  # every encoder sample
    assert abs(m["nis_samples"][1] - n / 33.3) < 3  # 30 frames/s
