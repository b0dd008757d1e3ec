"""tracking.png of a rig run whose folder holds steps without a sample (NaN time)."""

import numpy as np
import pytest

from shaketable.figures.plots import tracking_figure
from shaketable.sim.result import RunResult


@pytest.mark.slow
def test_steps_without_time_are_left_out_not_fatal(tmp_path):
    n = 2000
    t = np.arange(n) * 1e-3
    t[-1] = np.nan  # the last armed step's sample never came
    t[700] = np.nan
    sig = {name: np.sin(np.arange(n) * 1e-2) for name in
           ("x_ref_m", "x_m", "v_ref_m_s", "v_m_s", "a_ref_m_s2", "a_m_s2")}
    sig["t_s"] = t
    out = tracking_figure(RunResult(sig, {"motion": "m"}), tmp_path / "tracking.png")
    assert out.stat().st_size > 1000
