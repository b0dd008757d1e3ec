"""Lock step: `rig virtual --lockstep` + `rig run` reproduce `shaketable run` sample for sample."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from rigproc import batch_run, rig_run, virtual_rig

FIGURES = ("rmse_displacement_mm", "rmse_velocity_mm_s", "rmse_acceleration_m_s2",
           "nrmse_displacement_pct", "est_rmse_displacement_mm", "est_rmse_velocity_mm_s",
           "command_rms", "max_abs_current_a")


@pytest.mark.parametrize(("twin", "controller", "estimator", "seed", "structure", "fault"), [
    ("realistic", "fsmc", "aukf", 4, False, None),
    ("ideal", "pid", "none", 1, True, None),
    # A sensor fault acts where the rig delivers the reading: the same in both.
    ("realistic", "pid", "aukf", 2, False, "bias:linear_encoder@1+0.5=0.2mm"),
])
@pytest.mark.slow
def test_lockstep_reproduces_the_batch_run(tmp_path, twin, controller, estimator, seed,
                                           structure, fault):
    faults = ["--fault", fault] if fault else []
    common = ["--twin", twin, "--seed", str(seed), *faults] + (
        ["--structure"] if structure else [])
    opts = ["--duration", "2", "--controller", controller, "--estimator", estimator,
            "--seed", str(seed)] + (["--structure"] if structure else [])
    want = batch_run(tmp_path / "batch", *opts, "--twin", twin, *faults)
    if fault:
        assert want["faults"][0]["detected_at_s"] is not None
    with virtual_rig("--lockstep", *common) as port:
        p, got = rig_run(port, tmp_path / "rig", *opts)
        assert p.returncode == 0, p.stderr
        # A second session on the same rig is the same run again (re-seeded at HELLO): the
        # same path for every twin, so checked on the first case only.
        again = None
        if controller == "fsmc":
            p2, again = rig_run(port, tmp_path / "rig2", *opts)
            assert p2.returncode == 0, p2.stderr
    assert got["safety_stop"] is None and not got["partial"]
    assert got["steps"] == want["steps"]
    assert got["timing"]["mode"].startswith("lockstep")
    assert got["timing"]["p99_lateness_us"] is None  # skipped in lock step, and said so
    assert "skipped" in got["pretest"]["timing"]
    for name in FIGURES:
        if name in want:
            assert got[name] == pytest.approx(want[name], rel=1e-9, abs=0), name
            if again is not None:
                assert again[name] == got[name], name
    with h5py.File(tmp_path / "batch" / "signals.h5") as a, \
            h5py.File(tmp_path / "rig" / "signals.h5") as b:
        run = b["phase"][:] == 1
        assert run.sum() == a["x_m"].shape[0]
        for name in ("x_m", "v_m_s", "torque_cmd_n_m", "x_hat_m", "v_hat_m_s", "cam_x_m",
                     "acc_meas_m_s2", "enc_x_m", "iq_ref_a"):
            np.testing.assert_allclose(b[name][:][run], a[name][:], rtol=1e-9, atol=0,
                                       equal_nan=True, err_msg=name)
