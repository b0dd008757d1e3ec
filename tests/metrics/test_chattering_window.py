"""Table 6's window lies inside the record: a run's run-out at rest is not chattering."""

from __future__ import annotations

import math

import numpy as np

from shaketable.output.summary import command_metrics
from shaketable.sim.result import RunResult


def _run(end_s: float) -> RunResult:
    t = np.arange(0.0, end_s + 5e-4, 1e-3)
    u = 0.1 * np.sin(2 * np.pi * 40.0 * t)
    return RunResult(signals={"t_s": t, "torque_cmd_n_m": u}, meta={})


def test_a_record_ending_inside_the_window_has_no_table_6_figure() -> None:
    run = _run(16.0)  # a 12 s crop with 2 s of rest either side
    assert math.isfinite(command_metrics(run)["chattering_rms_10_15s"])
    m = command_metrics(run, record_end_s=14.0)
    assert math.isnan(m["chattering_rms_10_15s"]) and math.isnan(m["chattering_hf_rms_10_15s"])
    assert math.isfinite(m["command_rms"])
    full = command_metrics(run, record_end_s=15.0)["chattering_rms_10_15s"]
    assert abs(full - 0.1 / math.sqrt(2)) < 1e-3


def test_the_shipped_reference_knows_where_its_record_ends() -> None:
    from shaketable.campaign.references import prepare
    from shaketable.campaign.runs import RunSpec
    from shaketable.sim.config import load_config

    spec = RunSpec(record="kobe", motion="kobe", motion_id="builtin:kobe", structure=False,
                   config="PID", controller="pid", estimator="none", seed=0, duration_s=12.0,
                   scale=None, r0_factor=1.0, q0_factor=1.0, config_digest="")
    ref = prepare(spec, load_config())
    t_end = (ref.x_m.size - 1) * 1e-3
    assert abs(ref.record_end_s - 14.0) < 1e-9 and abs(t_end - 16.0) < 1e-9


def test_a_faster_played_record_ends_sooner() -> None:
    from shaketable.motions import scaling
    from shaketable.motions.library import load
    from shaketable.motions.processing import process

    ref = process(load("kobe"), 1000.0, duration_s=12.0)
    fast = scaling.compress_time(ref, 2.0)
    assert abs(ref.record_end_s - 14.0) < 1e-9 and abs(fast.record_end_s - 7.0) < 1e-9


def _spec(**kw):
    from shaketable.campaign.runs import RunSpec

    return RunSpec(record="kobe", motion="kobe", motion_id="builtin:kobe", structure=False,
                   config="SMC", controller="smc", estimator="none", seed=0, duration_s=2.5,
                   scale=None, r0_factor=1.0, q0_factor=1.0, config_digest="", **kw)


def test_a_scenarios_chattering_window_is_the_one_measured() -> None:
    """The scenario's [chattering] window_s reaches the campaign's runs: a 2.5 s run has a
    figure over 1-2 s and none over Table 6's 10-15 s; the default window keeps the keys."""
    from shaketable.campaign.references import prepare
    from shaketable.campaign.task import run_task
    from shaketable.sim.config import load_config

    assert _spec().key == _spec(chattering_window_s=(10.0, 15.0)).key
    assert _spec().key != _spec(chattering_window_s=(1.0, 2.0)).key
    cfg = load_config()
    rows = {}
    for window in (None, (1.0, 2.0)):
        spec = _spec(chattering_window_s=window)
        rows[window] = run_task(spec, prepare(spec, cfg), cfg)["row"]
    assert math.isnan(rows[None]["chattering_rms_10_15s"])
    assert rows[(1.0, 2.0)]["chattering_rms_10_15s"] > 0.0
    assert rows[(1.0, 2.0)]["chattering_hf_rms_10_15s"] >= 0.0
    assert rows[None]["command_rms"] == rows[(1.0, 2.0)]["command_rms"]


def test_the_report_names_the_window_it_measured() -> None:
    from shaketable.report.numbers import window_text

    assert window_text((10.0, 15.0)) == "10-15 s" and window_text([1.0, 2.5]) == "1-2.5 s"


def test_a_rig_runs_table_6_window_lies_inside_its_record(monkeypatch) -> None:
    import shaketable.output.summary as summary
    from shaketable.service.on_rig import rig_metrics

    monkeypatch.setattr(summary, "tracking_metrics", lambda result, band_hz: {})
    run = _run(16.0)
    n = run["t_s"].size
    measured = {k: np.zeros(n) for k in ("enc_x_m", "v_hat_m_s", "acc_meas_m_s2", "iq_ref_a")}
    run = RunResult(signals={**run.signals, **measured}, meta={})
    assert math.isfinite(rig_metrics(run, (0.1, 33.0))["chattering_rms_10_15s"])
    assert math.isnan(rig_metrics(run, (0.1, 33.0), record_end_s=14.0)["chattering_rms_10_15s"])
