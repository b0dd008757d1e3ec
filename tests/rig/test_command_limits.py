"""No command beyond the configured limit leaves the controller, and a sample no healthy rig
sends is a named safety stop: the detector on crafted samples, the client on the wire."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from shaketable.rig import protocol as p
from shaketable.rig.client import RigClient
from shaketable.sim import safety as sf
from shaketable.sim.datagram import N_SAMPLE, SMP

ENC_M = 5e-6
STROKE_M = 0.09


def _check(smp):
    th = sf.thresholds(sf.SafetyParams(), STROKE_M, ENC_M, 2e-6, 5000.0)
    value = np.zeros(1)
    d = sf.check(smp, 1, np.zeros(5), 0.0, 0.0, th, np.zeros(sf.N_ST), value)
    return d, value[0], sf.BAD_FIELDS[sf.bad_sample(smp, th, value)]


@pytest.mark.parametrize("index, bad, field", [
    (SMP.IQ_CMD, math.nan, "iq_cmd"), (SMP.VD, math.inf, "vd"), (SMP.VQ, -math.inf, "vq"),
    (SMP.IQ_MEAS, math.nan, "iq_meas"), (SMP.CAM_AGE, math.nan, "cam_age"),
    (SMP.CAM_X, math.inf, "cam_x"), (SMP.ENC, 2**31 - 1, "enc (position, m)"),
])
def test_a_sample_no_rig_sends_is_a_bad_sample_stop(index, bad, field):
    smp = np.zeros(N_SAMPLE)
    smp[SMP.CAM_X] = 0.0
    smp[index] = bad
    d, value, what = _check(smp)
    assert d == sf.DET.BAD_SAMPLE and what == field
    assert value == bad or (math.isnan(value) and math.isnan(bad)) or \
        value == pytest.approx(bad * ENC_M)
    assert sf.DET.BAD_SAMPLE in sf.IMMEDIATE_OFF
    text = sf.describe(d, value, 1.5, None, what)
    assert text.startswith(f"bad_sample: {field} = ") and "torque off at once" in text


def test_an_encoder_inside_the_plausible_travel_is_a_position_trip_not_a_bad_sample():
    smp = np.zeros(N_SAMPLE)
    smp[SMP.CAM_X] = math.nan  # no camera sample: allowed
    smp[SMP.ENC] = round(1.5 * STROKE_M / ENC_M)
    assert _check(smp)[0] == sf.DET.POSITION
    smp[SMP.ENC] = round(2.01 * STROKE_M / ENC_M)
    assert _check(smp)[0] == sf.DET.BAD_SAMPLE


@pytest.fixture
def wire():
    """A RigClient connected to a local socket standing for the rig."""
    rig = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rig.bind(("127.0.0.1", 0))
    rig.settimeout(2.0)
    client = RigClient("127.0.0.1", rig.getsockname()[1])
    p.HEADER.pack_into(client.tx, 0, p.MAGIC, p.VERSION, p.T_COMMAND, client.session)
    yield client, rig
    client.sock.close()
    rig.close()


@pytest.mark.parametrize("torque, flags, want_torque, want_flags", [
    (1.8e136, p.CF_ENABLE, 30.0, p.CF_ENABLE),
    (-31.0, p.CF_ENABLE, -30.0, p.CF_ENABLE),
    (12.5, p.CF_ENABLE, 12.5, p.CF_ENABLE),
    (math.nan, p.CF_ENABLE, 0.0, 0),
    (-math.inf, p.CF_ENABLE, 0.0, 0),
])
def test_every_command_on_the_wire_is_within_the_limit(wire, torque, flags, want_torque,
                                                       want_flags):
    client, rig = wire
    client.limit_n_m = 30.0
    sent = client.send_command(7, torque, flags)
    c = p.unpack_command(rig.recv(64))
    assert c.torque_n_m == want_torque == sent == client.last_torque
    assert c.flags == want_flags and c.sample_seq == 7


def test_no_torque_at_all_before_the_loop_sets_the_limit(wire):
    client, rig = wire
    client.send_command(1, 5.0, p.CF_ENABLE)
    assert p.unpack_command(rig.recv(64)).torque_n_m == 0.0


def test_an_interrupt_is_described_by_its_cause_not_a_nan_value():
    text = sf.describe(sf.DET.INTERRUPT, math.nan, 0.5, None)
    assert "nan" not in text and "SIGINT or SIGTERM" in text and "ramped down" in text
