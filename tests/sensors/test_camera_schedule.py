"""The camera's frame schedule, shared by the batch runner and the virtual rig."""

from __future__ import annotations

import numpy as np

from shaketable.sensors.camera import CameraParams, ModelCamera
from shaketable.sensors.camera_schedule import CameraSchedule


def _schedule(jitter):
    cam = ModelCamera(CameraParams(noise_m=0.0, blur_noise_per_m=0.0))
    n = 400
    return CameraSchedule(cam, n, 1e-3, np.asarray(jitter, float), np.zeros(len(jitter), bool),
                          np.random.default_rng(0)), n


def test_frames_are_delivered_after_exposure_and_latency():
    s, n = _schedule(np.zeros(12))
    x = np.arange(n + 1) * 1e-4
    got = {}
    for k in range(n):
        s.measure_ready(k, x)
        d = s.delivery(k)
        if d is not None:
            got[k] = d
    # Frame 0 is exposed over steps 0..8 and available 58 ms after its start.
    assert min(got) == 58
    value, age = got[58]
    assert value == np.mean(x[0:9]) and abs(age - 0.054) < 1e-12


def test_a_late_frame_does_not_block_the_ones_after_it():
    # Frame 1 is delivered 70 ms late, after frame 2: both still reach the loop, in time order.
    s, n = _schedule([0.0, 0.070, 0.0] + [0.0] * 9)
    x = np.zeros(n + 1)
    steps = []
    for k in range(n):
        s.measure_ready(k, x)
        if s.delivery(k) is not None:
            steps.append(k)
    assert len(steps) == 11 and steps == sorted(steps)  # frame 11 falls past the run
