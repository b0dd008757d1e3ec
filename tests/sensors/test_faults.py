"""Sensor faults: parsing, injection of every kind, detection, isolation, recovery."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.output.summary import fault_metrics, tracking_metrics
from shaketable.sim.config import load_config
from shaketable.sim.datagram import N_SAMPLE, SMP
from shaketable.sim.faults import apply_faults, fault_table, parse_fault
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import simulate
from shaketable.units import G

SCALES = (5e-6, 1e-6, 3e-3)  # m per count (linear, shaft at the table), m/s^2 per DAQ code


def test_parse_accepts_the_documented_forms():
    f = parse_fault("freeze:linear_encoder@8")
    assert (f.kind, f.channel, f.start_s, f.duration_s, f.value) == (
        "freeze", "linear_encoder", 8.0, None, None)
    f = parse_fault("dropout:camera@10+5")
    assert f.end_s == 15.0
    assert parse_fault("bias:accelerometer@5=0.05g").value == pytest.approx(0.05 * G)
    assert parse_fault("bias:accelerometer@5=-0.3m/s2").value == pytest.approx(-0.3)
    assert parse_fault("drift:camera@2+4=1mm").value == pytest.approx(1e-3)
    assert parse_fault("noise:linear_encoder@1=20um").value == pytest.approx(20e-6)
    assert parse_fault("spikes:linear_encoder@1=5").value == 5.0


@pytest.mark.parametrize(("spec", "part"), [
    ("freeze:linear_encoder", "not of the form"),
    ("melt:camera@1", "KIND 'melt'"),
    ("freeze:lidar@1", "CHANNEL 'lidar'"),
    ("freeze:camera@soon", "START"),
    ("freeze:camera@1+0", "DURATION"),
    ("bias:camera@1", "VALUE"),
    ("freeze:camera@1=2mm", "VALUE"),
    ("bias:accelerometer@1=3mm", "needs a unit"),
    ("noise:camera@1=-2mm", "must be > 0"),
])
def test_parse_names_the_wrong_part(spec, part):
    with pytest.raises(ConfigError, match=part) as exc:
        parse_fault(spec)
    assert "\n" not in str(exc.value) and "KIND:CHANNEL@START" in str(exc.value)


def _inject(spec: str, n: int = 4000, value: float = 100.0, channel: int = SMP.ENC):
    """The sample's channel after apply_faults, for a constant clean reading ``value``."""
    faults = [parse_fault(spec)]
    fp = fault_table(faults, 1e-3, SCALES)
    fs = np.zeros((1, 2))
    spike_p = np.array([(faults[0].value or 0.0) * 1e-3])
    out = np.empty(n)
    smp = np.zeros(N_SAMPLE)
    for k in range(n):
        smp[:] = 0.0
        smp[channel] = value + (k if channel == SMP.ENC else 0.0)
        apply_faults(k, smp, fp, fs, 7, spike_p)
        out[k] = smp[channel]
    return out


def test_each_kind_acts_as_documented():
    k = np.arange(4000)
    clean = 100.0 + k
    d = _inject("dropout:linear_encoder@1+1")
    assert np.all(np.isnan(d[1000:2000])) and np.array_equal(d[2000:], clean[2000:])
    f = _inject("freeze:linear_encoder@1+1")
    assert np.all(f[1000:2000] == clean[1000]) and np.array_equal(f[:1000], clean[:1000])
    b = _inject("bias:linear_encoder@1=50um")
    assert np.array_equal(b[1000:] - clean[1000:], np.full(3000, 10.0))  # 10 counts
    r = _inject("drift:linear_encoder@1=5mm")  # 5 mm/s = 1 count per ms
    assert np.array_equal(r[1000:] - clean[1000:], k[1000:] - 1000)
    nz = _inject("noise:linear_encoder@0=50um") - clean
    assert np.std(nz) == pytest.approx(10.0, rel=0.1) and np.all(nz == np.round(nz))
    sp = _inject("spikes:linear_encoder@0=20") - clean  # 20 per second, 1 mm = 200 counts
    hits = np.flatnonzero(sp != 0)
    assert 50 <= hits.size <= 115 and np.all(np.abs(sp[hits]) == 200.0)
    sat = _inject("saturate:accelerometer@0=0.3m/s2", value=300.0, channel=SMP.ACC)
    assert np.all(sat == 100.0)  # 0.3 m/s^2 is 100 codes of 3e-3


def test_camera_faults_act_on_delivered_frames_only():
    out = _inject("bias:camera@0=1mm", value=np.nan, channel=SMP.CAM_X)
    assert np.all(np.isnan(out))  # no frame, nothing to bias
    out = _inject("bias:camera@0=1mm", value=0.02, channel=SMP.CAM_X)
    assert np.allclose(out, 0.021)


@pytest.fixture(scope="module")
def case():
    cfg = load_config()
    prep = prepare_reference("northridge-mul009", cfg, duration_s=12.0)
    clean = simulate(prep.reference, cfg, controller="pid", estimator="aukf", seed=1)
    return cfg, prep.reference, clean


def _run(case, *specs, estimator="aukf"):
    cfg, ref, _ = case
    return simulate(ref, cfg, controller="pid", estimator=estimator, seed=1,
                    faults=[parse_fault(s) for s in specs])


@pytest.mark.parametrize("spec", [
    "freeze:linear_encoder@5+3",
    "bias:linear_encoder@5+3=1mm",
    # followed by the filter (its most precise channel); caught by the encoder pair
    "drift:linear_encoder@5+3=2mm",
    "spikes:linear_encoder@5+3=5",
    "noise:accelerometer@5+3=1g",
    # clipped at a tenth of the record's 0.14 g: milder clipping shows only at the peaks
    "saturate:accelerometer@5+3=0.01g",
    "bias:camera@5+3=5mm",
])
@pytest.mark.slow
def test_faults_are_detected_isolated_and_the_channel_taken_back(case, spec):
    r = _run(case, spec)
    (f,) = fault_metrics(r)["faults"]
    assert f["detected_at_s"] is not None and f["detected_at_s"] - 5.0 < 0.5, f
    assert f["recovered_at_s"] is not None and f["recovered_at_s"] > 8.0, f
    # isolated while faulty: a clipped accelerometer may look consistent for a few samples
    # (the table's acceleration inside the clip) and be let back in briefly, no more
    assert f["isolated_share_of_fault_pct"] >= 95.0, f
    assert r.meta["safety_stop"] is None
    assert fault_metrics(r)["false_alarms_total"] == 0


@pytest.mark.slow
def test_isolation_keeps_the_tracking_and_r_is_not_learned(case):
    _, _, clean = case
    r = _run(case, "noise:accelerometer@5+3=1g")
    # The adaptive R of the accelerometer ends where the fault-free run's does.
    assert r["r_acc"][-1] == pytest.approx(clean["r_acc"][-1], rel=0.5)
    frozen = _run(case, "freeze:linear_encoder@5+3")
    base = tracking_metrics(clean)["rmse_displacement_mm"]
    assert tracking_metrics(frozen)["rmse_displacement_mm"] < 10 * base
    no_fdi = replace(case[0], fault_detection=replace(case[0].fault_detection, enabled=False))
    blind = simulate(case[1], no_fdi, controller="pid", estimator="aukf", seed=1,
                     faults=[parse_fault("freeze:linear_encoder@5+3")])
    assert (tracking_metrics(blind)["rmse_displacement_mm"]
            > tracking_metrics(frozen)["rmse_displacement_mm"])


def test_fault_free_run_is_the_same_with_detection_on_or_off(case):
    cfg, ref, clean = case
    assert fault_metrics(clean)["false_alarms_total"] == 0
    off = replace(cfg, fault_detection=replace(cfg.fault_detection, enabled=False))
    r = simulate(ref, off, controller="pid", estimator="aukf", seed=1)
    for name in ("x_m", "x_hat_m", "torque_cmd_n_m", "r_acc"):
        np.testing.assert_array_equal(r[name], clean[name])
    # and the shaft encoder's standby is never used
    r = simulate(ref, _no_standby(cfg), controller="pid", estimator="aukf", seed=1)
    for name in ("x_m", "x_hat_m", "torque_cmd_n_m", "r_acc"):
        np.testing.assert_array_equal(r[name], clean[name])


def test_a_dropout_of_the_raw_encoder_holds_its_last_value(case):
    cfg, ref, _ = case
    r = simulate(ref, cfg, controller="pid", estimator="none",
                 faults=[parse_fault("dropout:linear_encoder@5+0.2")])
    assert r.meta["safety_stop"] is None and np.all(np.isfinite(r["torque_cmd_n_m"]))
    assert math.isnan(r["enc_x_m"][5100])


def _no_standby(cfg):
    return replace(cfg, fault_detection=replace(cfg.fault_detection, shaft_standby=False))


@pytest.mark.slow
def test_fsmc_rides_through_a_frozen_linear_encoder_on_the_shaft_encoder(case):
    # Issue 16's case: the FSMC feeds back the load estimate, which on the camera and the
    # accelerometer alone drifts the table away; the shaft encoder standing in keeps it.
    cfg, ref, _ = case
    kw = dict(controller="fsmc", estimator="aukf", seed=1)
    clean = simulate(ref, cfg, **kw)
    frozen = simulate(ref, cfg, faults=[parse_fault("freeze:linear_encoder@5")], **kw)
    (f,) = fault_metrics(frozen)["faults"]
    assert f["detected_at_s"] is not None and f["detected_at_s"] - 5.0 < 0.5, f
    assert frozen.meta["safety_stop"] is None
    base = tracking_metrics(clean)["rmse_displacement_mm"]
    assert tracking_metrics(frozen)["rmse_displacement_mm"] < 3.0 * base
    alone = simulate(ref, _no_standby(cfg), faults=[parse_fault("freeze:linear_encoder@5")],
                     **kw)
    assert tracking_metrics(alone)["rmse_displacement_mm"] > 3.0 * base


def test_the_estimate_follows_the_shaft_encoder_through_a_linear_encoder_dropout(case):
    cfg, ref, _ = case
    spec = [parse_fault("dropout:linear_encoder@5+3")]
    errs = []
    for c in (cfg, _no_standby(cfg)):
        r = simulate(ref, c, controller="pid", estimator="aukf", seed=1, faults=spec)
        k = slice(5000, 8000)
        errs.append(np.sqrt(np.mean((r["x_hat_m"][k] - r["x_m"][k]) ** 2)))
    # within the screw's error budget with the standby, the camera's millimetre without it
    assert errs[0] < 30e-6 < errs[1], errs


def test_the_standby_only_stands_in_for_a_missing_or_isolated_linear_encoder():
    from shaketable.estimators import layout as lo
    from shaketable.estimators.factory import default_q, default_r, make_estimator
    from shaketable.estimators.model import EstimatorModelParams

    model = EstimatorModelParams()
    u = (0.0, 0.0, 0.0)
    est = make_estimator("aukf", model, default_q(), default_r(), shaft_m_per_count=2e-6)
    assert est.p[lo.P_SB_ON] == 1.0
    # linear encoder present: the shaft's 0.1 mm does not move the estimate
    for _ in range(50):
        est.step(u, (0.0, 0.0, 0.0, 1e-4), (1, 0, 1, 1), (0, 0, 0, 0))
    assert abs(est.fb[0]) < 1e-6 and est.diagnostics()["standby_steps"] == 0
    # linear encoder missing: the estimate goes to the shaft's reading
    for _ in range(200):
        est.step(u, (np.nan, 0.0, 0.0, 1e-4), (0, 0, 1, 1), (0, 0, 0, 0))
    assert est.fb[0] == pytest.approx(1e-4, rel=0.05)
    assert est.diagnostics()["standby_steps"] == 200
    # three channels given: no standby
    est3 = make_estimator("aukf", model, default_q(), default_r(), shaft_m_per_count=2e-6)
    for _ in range(200):
        est3.step(u, (np.nan, 0.0, 0.0), (0, 0, 1), (0, 0, 0))
    assert abs(est3.fb[0]) < 1e-6
    # the anchors that estimate R per channel run without it
    for name in ("sage-husa", "vb-akf"):
        a = make_estimator(name, model, default_q(), default_r(), shaft_m_per_count=2e-6)
        assert a.p[lo.P_SB_ON] == 0.0


def test_a_shaft_encoder_fault_is_caught_by_the_encoder_pair_and_leaves_the_estimate(case):
    # The filters do not fuse the shaft encoder while the linear one is healthy; the pair test
    # withdraws it from standby duty while the two disagree, the camera siding with the linear.
    _, _, clean = case
    r = _run(case, "bias:shaft_encoder@5+3=1mm")
    (f,) = fault_metrics(r)["faults"]
    assert f["detected_at_s"] is not None and f["detected_at_s"] - 5.0 < 0.5, f
    assert f["recovered_at_s"] is not None and f["recovered_at_s"] >= 8.0, f
    assert fault_metrics(r)["false_alarms_total"] == 0
    np.testing.assert_array_equal(r["x_hat_m"], clean["x_hat_m"])


@pytest.mark.parametrize("estimator", ["ekf", "ukf", "aekf", "aukf"])
@pytest.mark.slow
def test_a_biased_linear_encoder_is_isolated_and_the_shaft_encoder_kept(case, estimator):
    # The shaft encoder reads the screw, the linear encoder the table: a 10 mm step in the
    # linear one is a disagreement the camera settles for the shaft encoder, which then stands
    # in. The innovation gate holds the estimate off the jump for a few samples, so a referee
    # comparing the camera with the estimate instead of the encoders blamed the shaft encoder.
    r = _run(case, "bias:linear_encoder@5+3=10mm", estimator=estimator)
    (f,) = fault_metrics(r)["faults"]
    assert f["detected_at_s"] is not None and f["detected_at_s"] - 5.0 < 0.05, f
    assert f["isolated_share_of_fault_pct"] == 100.0, f
    assert fault_metrics(r)["false_alarms"]["shaft"] == 0
    assert r.meta["safety_stop"] is None
    assert not np.any(r["isolated_shaft"])
    k = slice(5100, 8000)
    err = np.sqrt(np.mean((r["x_hat_m"][k] - r["x_m"][k]) ** 2))
    assert err < 50e-6, err  # on the shaft encoder, within a few times the screw's budget


@pytest.mark.slow
def test_a_frozen_encoder_is_isolated_while_the_accelerometer_is_out(case):
    # Two faults: spikes isolate the accelerometer, then the linear encoder freezes. The
    # consistency test isolates one channel at a time; a frozen channel is still isolated.
    r = _run(case, "spikes:accelerometer@4+4=20", "freeze:linear_encoder@5+3")
    by_channel = {f["channel"]: f for f in fault_metrics(r)["faults"]}
    assert by_channel["accelerometer"]["detected_at_s"] - 4.0 < 0.5, by_channel
    assert by_channel["linear_encoder"]["detected_at_s"] - 5.0 < 0.1, by_channel
    assert r.meta["safety_stop"] is None
    k = slice(5100, 8000)
    assert np.sqrt(np.mean((r["x_hat_m"][k] - r["x_m"][k]) ** 2)) < 50e-6
