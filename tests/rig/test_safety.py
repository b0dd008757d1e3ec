"""The interlocks' detectors, the ramps and the plan played on a rig."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.rig.rtloop import PH, build_plan
from shaketable.sim import safety as sf
from shaketable.sim.config import load_config
from shaketable.sim.datagram import N_SAMPLE, SMP

ENC_M, SHAFT_M = 5e-6, 2e-6  # per count (the shaft's through the screw)


def _th(**kw):
    return sf.thresholds(sf.SafetyParams(**kw), 0.09, ENC_M, SHAFT_M, 5000.0)


def _run(samples, fbs, th, xref=0.0, torque=0.0):
    st = np.zeros(sf.N_ST)
    value = np.zeros(1)
    for i, (smp, fb) in enumerate(zip(samples, fbs, strict=True)):
        d = sf.check(smp, 1, fb, xref, torque, th, st, value)
        if d != sf.DET.NONE:
            return d, i, value[0]
    return sf.DET.NONE, len(samples), math.nan


def _sample(enc=0, shaft=0, acc=0, cam=0.0, status=0):
    s = np.zeros(N_SAMPLE)
    s[SMP.ENC], s[SMP.SHAFT], s[SMP.ACC], s[SMP.CAM_X], s[SMP.STATUS] = (enc, shaft, acc, cam,
                                                                         status)
    return s


def test_frozen_encoder_trips_only_while_the_shaft_moves():
    th = _th()
    fb = np.array([0.0, 0.05, 0.0, 0.0, 1.0])
    # The stage moves 0.1 mm/ms per the shaft encoder; the linear encoder is stuck.
    moving = [_sample(enc=100, shaft=50 * i, acc=i % 7) for i in range(200)]
    d, i, v = _run(moving, [fb] * 200, th)
    assert d == sf.DET.STALE_ENCODER and 49 <= i <= 51 and v == pytest.approx(0.05, abs=2e-3)
    # At rest both stand still: no trip.
    still = [_sample(enc=100, shaft=0, acc=i % 7) for i in range(200)]
    assert _run(still, [fb] * 200, th)[0] == sf.DET.NONE


def test_limits_nan_status_and_camera():
    th = _th()
    ok = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    assert _run([_sample(enc=int(0.086 / ENC_M))], [ok], th)[0] == sf.DET.POSITION
    assert _run([_sample()], [np.array([0.0, 0.3, 0, 0, 1])], th)[0] == sf.DET.VELOCITY
    assert _run([_sample()], [np.array([0.0, 0.0, 50, 0, 1])], th)[0] == sf.DET.ACCELERATION
    assert _run([_sample()], [ok], th, torque=31.0)[0] == sf.DET.COMMAND
    assert _run([_sample()], [ok], th, xref=0.03)[0] == sf.DET.TRACKING_ERROR
    assert _run([_sample()], [np.array([np.nan, 0, 0, 0, 1])], th)[0] == sf.DET.NAN
    assert _run([_sample(status=1)], [ok], th)[0] == sf.DET.LIMIT_SWITCH
    assert _run([_sample(status=8)], [ok], th)[0] == sf.DET.DRIVE_FAULT
    # ARMED | WATCHDOG: the rig's watchdog, named as such, not a drive fault
    assert _run([_sample(status=0x50)], [ok], th)[0] == sf.DET.RIG_WATCHDOG
    assert _run([_sample(status=0x58)], [ok], th)[0] == sf.DET.DRIVE_FAULT
    no_cam = [_sample(acc=i % 5, cam=np.nan) for i in range(600)]
    d, i, _ = _run(no_cam, [ok] * 600, th)
    assert d == sf.DET.STALE_CAMERA and i == 499


def test_ramp_down_stays_within_the_deceleration():
    out = np.zeros(3)
    a = 5.0
    xs, vs = [], []
    for i in range(200):
        done = sf.ramp_down_ref(0.01, -0.1, a, i * 1e-3, out)
        xs.append(out[0])
        vs.append(out[1])
    assert done and vs[-1] == 0.0
    assert np.max(np.abs(np.diff(vs))) <= a * 1e-3 + 1e-12
    assert xs[-1] == pytest.approx(0.01 - 0.5 * 0.1**2 / a)


def test_plan_ramps_in_from_the_measured_position():
    cfg = load_config()
    n = 1000
    ref = SimpleNamespace(x_m=np.zeros(n), v_m_s=np.zeros(n), a_m_s2=np.zeros(n))
    plan, phase, i0 = build_plan(ref, 0.004, cfg)  # re-armed 4 mm off centre
    assert i0 > 0 and plan[0, 0] == pytest.approx(0.004) and np.all(phase[:i0] == PH.RAMP_IN)
    assert np.all(phase[i0:i0 + n] == PH.RUN) and plan[0, i0 - 1] == pytest.approx(0, abs=1e-6)
    assert np.max(np.abs(plan[1])) <= cfg.safety.ramp_velocity_m_s + 1e-12
    assert np.max(np.abs(plan[2])) <= cfg.safety.ramp_accel_m_s2 + 1e-12
    plan0, _, i00 = build_plan(ref, 0.0, cfg)  # already there: no ramp, the record as it is
    assert i00 == 0 and np.array_equal(plan0[:, :n], np.zeros((3, n)))


def test_bad_safety_value_is_a_config_error(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[safety]\nmissed_deadlines_in_row = 0\n")
    with pytest.raises(ConfigError, match="missed_deadlines_in_row"):
        load_config(p)
    p.write_text("[safety]\nmax_velocity_m_s = -1\n")
    with pytest.raises(ConfigError, match="max_velocity_m_s"):
        load_config(p)
