"""The tuned Q ([q_tuning]) is the one start of the comparison, campaigns and single runs."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.studies.q_tuning import resolve_q0_factor, tuned_q0_factor


def test_comparison_and_campaign_start_from_the_tuned_q_and_a_single_run_from_one():
    from shaketable.campaign.definition import build
    from shaketable.estimators.factory import default_q
    from shaketable.sim.config import load_config
    from shaketable.sim.runner import build_estimator
    from shaketable.studies.scenarios import load_scenario

    q = tuned_q0_factor()
    assert q == pytest.approx(3.162)
    assert load_scenario().q0_factor == q
    assert build({"suite": "fema-farfield"}).q0_factor == q
    _, est = build_estimator("ekf", load_config())
    np.testing.assert_allclose(est.Q, default_q())  # RUN_Q0_FACTOR: see runner.py for why
    _, est = build_estimator("ekf", load_config(), q0_factor=q)
    np.testing.assert_allclose(est.Q, q * default_q())


def test_the_papers_premise_stays_reachable(tmp_path):
    from shaketable.campaign.definition import build
    from shaketable.studies.scenarios import load_scenario

    packaged = (resources.files("shaketable") / "data" / "scenario.toml").read_text()
    copy = tmp_path / "paper.toml"
    copy.write_text(packaged.replace('q0_factor = "tuned"', "q0_factor = 0.1", 1))
    assert load_scenario(copy).q0_factor == 0.1
    assert build({"suite": "fema-farfield", "q0_factor": 0.1}).q0_factor == 0.1


@pytest.mark.parametrize("bad", ["tunned", -1.0, 0.0])
def test_a_bad_q0_factor_is_refused_with_the_choices(bad):
    with pytest.raises(ConfigError, match="q0_factor"):
        resolve_q0_factor(bad, "filters.q0_factor")
