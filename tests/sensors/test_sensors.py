"""Sensor models: encoder quantisation, accelerometer saturation, filter and noise level."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shaketable.sensors.accelerometer import AccelerometerParams, daq_sample, rc_filter_substep
from shaketable.sensors.camera import CameraParams, ModelCamera
from shaketable.sensors.encoder import LinearEncoderParams, ShaftEncoderParams, quantize
from shaketable.units import G


def test_encoder_quantisation_is_a_counter():
    res = LinearEncoderParams().resolution_m
    rng = np.random.default_rng(1)
    xs = rng.uniform(-0.09, 0.09, 5000)
    q = np.array([quantize(x, res) for x in xs])
    counts = q / res
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    err = xs - q
    assert np.all(np.abs(err) <= res / 2 + 1e-15)
    assert abs(np.mean(err)) < 0.05 * res  # zero-mean: the filters' R = res^2 / 12 holds
    assert np.mean(err**2) == pytest.approx(res**2 / 12, rel=0.1)


def test_shaft_encoder_resolution():
    enc = ShaftEncoderParams()
    assert enc.resolution_rad == pytest.approx(2 * math.pi / 10000)


def test_accelerometer_saturates_at_its_range():
    ap = AccelerometerParams(noise_density_g_rt_hz=0.0, bias_g=0.0).pack()
    y = 0.0
    for _ in range(5000):  # 0.5 s at 10 kHz, many filter time constants
        y = rc_filter_substep(ap, y, 3.0 * G, 0.0, 0.0, 1e-4)
    assert y == pytest.approx(1.7 * G, rel=1e-6)
    assert daq_sample(ap, y, 0.0, 0.0) == pytest.approx(1.7 * G, abs=AccelerometerParams().lsb_m_s2)
    y = 0.0
    for _ in range(5000):
        y = rc_filter_substep(ap, y, 1.0 * G, 0.0, 0.0, 1e-4)
    assert y == pytest.approx(1.0 * G, rel=1e-6)


def test_accelerometer_noise_matches_the_datasheet_density():
    acc = AccelerometerParams(bias_g=0.0, emi_g_per_a=0.0)
    ap = acc.pack()
    rng = np.random.default_rng(3)
    h = 1e-4
    z = rng.standard_normal(400_000)
    y, out = 0.0, []
    for i, zi in enumerate(z):
        y = rc_filter_substep(ap, y, 0.0, 0.0, zi, h)
        if i % 10 == 9:
            out.append(daq_sample(ap, y, 0.0, 0.0))
    var = np.var(out[100:])
    assert var == pytest.approx(acc.noise_variance_m2_s4(), rel=0.1)


def test_daq_quantisation_step():
    acc = AccelerometerParams()
    ap = acc.pack()
    v = daq_sample(ap, 0.123456, 0.0, 0.0)
    assert (v / acc.lsb_m_s2) == pytest.approx(round(v / acc.lsb_m_s2), abs=1e-9)
    assert abs(v - 0.123456) <= acc.lsb_m_s2 / 2 + 1e-12


def test_model_camera_is_seeded_and_flags_bad_input():
    cam = ModelCamera(CameraParams())
    pos = np.linspace(0.01, 0.0105, 9)
    a = cam.measure(pos, np.random.default_rng(5))
    b = cam.measure(pos, np.random.default_rng(5))
    assert a == b
    assert abs(a - pos.mean()) < 5e-4
    assert math.isnan(cam.measure(np.array([np.nan, 0.0]), np.random.default_rng(0)))
