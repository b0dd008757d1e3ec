"""Chattering metrics on known signals, and the FSMC vs SMC on the lead's twin (Kobe)."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.errors import ShaketableError
from shaketable.metrics.chattering import command_rms, hf_power_pct, window_rms


def test_metrics_on_known_signals() -> None:
    t = np.arange(20000) * 1e-3
    lo = 2.0 * np.sin(2 * np.pi * 3.0 * t)  # power 2
    hi = 1.0 * np.sin(2 * np.pi * 120.0 * t)  # power 0.5
    u = 5.0 + lo + hi
    assert command_rms(t, lo) == pytest.approx(np.sqrt(2.0), rel=1e-3)
    assert window_rms(t, np.where(t < 10, 0.0, 3.0)) == pytest.approx(3.0)
    assert window_rms(t, u, 10.0, 15.0) == pytest.approx(np.sqrt(25 + 2 + 0.5), rel=1e-3)
    # The mean is removed: 0.5 / 2.5 of the power is above 25 Hz.
    assert hf_power_pct(t, u) == pytest.approx(20.0, abs=0.5)
    assert hf_power_pct(t, lo) < 0.1
    with pytest.raises(ShaketableError):
        window_rms(t, u, 30.0, 40.0)
    with pytest.raises(ShaketableError):
        hf_power_pct(t, u, cutoff_hz=600.0)
    with pytest.raises(ShaketableError):
        command_rms(t, u[:-1])


@pytest.mark.slow
def test_fsmc_chatters_less_than_smc_on_kobe(kobe_at2) -> None:
    from shaketable.output.summary import command_metrics
    from shaketable.sim import runner
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference

    cfg = load_config()
    ref = prepare_reference(str(kobe_at2), cfg, duration_s=16.0).reference
    m = {c: command_metrics(runner.simulate(ref, cfg, controller=c, estimator="none", seed=0))
         for c in ("smc", "fsmc", "smc-sign")}
    # Measured (bare table, exact-model-free twin, encoder feedback): SMC 0.1265 N m,
    # FSMC 0.1255 N m RMS over 10-15 s; above 25 Hz 13.3 % vs 10.5 % of the power.
    assert m["fsmc"]["chattering_rms_10_15s"] < m["smc"]["chattering_rms_10_15s"]
    assert m["fsmc"]["command_hf_power_pct"] < 0.9 * m["smc"]["command_hf_power_pct"]
    assert m["smc-sign"]["chattering_rms_10_15s"] > 3.0 * m["smc"]["chattering_rms_10_15s"]
