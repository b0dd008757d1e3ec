"""The live camera on a video rendered by vision/render.py: newest measurement, its age,
never blocking the caller."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from shaketable.errors import VisionError
from shaketable.rig.live_camera import LiveCamera
from shaketable.vision.render import ImagerParams
from shaketable.vision.video import render_video


def test_live_camera_tracks_a_rendered_video(tmp_path):
    t = np.arange(0, 1.5, 1e-3)
    x = 0.02 * np.sin(2 * np.pi * 1.0 * t)
    cam = ImagerParams()
    rv = render_video(tmp_path / "v.avi", t, x, cam, np.random.default_rng(1))
    got: list[tuple[float, float, int]] = []
    longest = 0.0
    with LiveCamera(str(rv.path), (40.0, 30.0), exposure_s=cam.exposure_s) as lc:
        end = time.monotonic() + 10.0
        while lc.running and time.monotonic() < end:
            c0 = time.perf_counter()
            x_m, age, i = lc.latest_frame()
            longest = max(longest, time.perf_counter() - c0)
            if i >= 0:
                got.append((x_m, age, i))
            time.sleep(1e-3)
    assert len(got) >= 0.8 * rv.t_s.size  # nearly every frame reached the loop
    idx = np.array([g[2] for g in got])
    assert np.all(np.diff(idx) > 0)  # newest only, never twice
    meas = np.array([g[0] for g in got])
    truth = rv.x_true_m[idx] - rv.x_true_m[0]  # positions relative to where the mark started
    assert np.max(np.abs(meas - truth)) < 3e-4  # within 0.3 mm
    ages = np.array([g[1] for g in got])
    assert np.all(ages >= 0.5 * cam.exposure_s) and np.median(ages) < 0.5
    assert longest < 0.05  # latest() returns at once (a loose bound, not a timing test)
    assert math.isnan(LiveCamera(str(rv.path)).latest()[0])  # nothing before the thread runs


def test_bad_source_is_a_clear_error(tmp_path):
    with pytest.raises(VisionError, match="cannot be opened"):
        LiveCamera(str(tmp_path / "missing.avi"))
