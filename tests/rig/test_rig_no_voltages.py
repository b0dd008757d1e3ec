"""A drive without a voltage monitor: `rig virtual --no-voltages` says so in its handshake,
`rig run` takes the current-input model, and in lock step reproduces the batch run with
`--filter-input current`."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from rigproc import batch_run, rig_run, virtual_rig


@pytest.mark.slow
def test_lockstep_without_voltages_reproduces_the_current_input_batch_run(tmp_path):
    opts = ["--duration", "2", "--controller", "fsmc", "--estimator", "ukf", "--seed", "3"]
    want = batch_run(tmp_path / "batch", *opts, "--twin", "realistic",
                     "--filter-input", "current")
    with virtual_rig("--lockstep", "--no-voltages", "--twin", "realistic", "--seed", "3") as port:
        p, got = rig_run(port, tmp_path / "rig", *opts)
        assert p.returncode == 0, p.stderr
        assert "filter model: current input (the rig reports no drive voltages" in p.stderr
        p2, _ = rig_run(port, tmp_path / "rig-aukf", *opts[:5], "aukf", *opts[6:])
    # the adaptive filters cannot take the current: refused in one line, exit 2
    last = p2.stderr.strip().splitlines()[-1]
    assert p2.returncode == 2 and last.startswith("error: estimator 'aukf'"), p2.stderr
    assert "current" in last
    assert got["safety_stop"] is None and not got["partial"]
    assert got["filter_input"] == "current"
    assert 'input = "current"' in (tmp_path / "rig" / "config.toml").read_text()
    for name in ("rmse_displacement_mm", "est_rmse_velocity_mm_s", "command_rms"):
        assert got[name] == pytest.approx(want[name], rel=1e-9, abs=0), name
    with h5py.File(tmp_path / "batch" / "signals.h5") as a, \
            h5py.File(tmp_path / "rig" / "signals.h5") as b:
        run = b["phase"][:] == 1
        assert np.all(np.isnan(b["vd_v"][:][run]))  # the rig sent no voltages
        for name in ("x_m", "torque_cmd_n_m", "x_hat_m", "v_hat_m_s", "tload_hat_n_m"):
            np.testing.assert_allclose(b[name][:][run], a[name][:], rtol=1e-9, atol=0,
                                       equal_nan=True, err_msg=name)


def test_bad_sample_takes_nan_voltages_only_from_a_rig_that_said_so():
    from shaketable.sim import safety as sf
    from shaketable.sim.datagram import N_SAMPLE, SMP
    from shaketable.sim.safety import SafetyParams

    smp = np.zeros(N_SAMPLE)
    smp[SMP.VD] = smp[SMP.VQ] = np.nan
    value = np.zeros(1)
    with_volts = sf.thresholds(SafetyParams(), 0.1, 1e-6, 1e-6, 1e4)
    without = sf.thresholds(SafetyParams(), 0.1, 1e-6, 1e-6, 1e4, no_voltages=True)
    assert sf.BAD_FIELDS[sf.bad_sample(smp, with_volts, value)] == "vd"
    assert sf.bad_sample(smp, without, value) == 0
    smp[SMP.VQ] = np.inf  # an infinite voltage is still a broken sample
    assert sf.BAD_FIELDS[sf.bad_sample(smp, without, value)] == "vq"
