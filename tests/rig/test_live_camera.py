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


@pytest.mark.slow
@pytest.mark.realtime
def test_live_camera_tracks_a_rendered_video(tmp_path):
    t = np.arange(0, 1.5, 1e-3)
    x = 0.02 * np.sin(2 * np.pi * 1.0 * t)
    cam = ImagerParams()
    rv = render_video(tmp_path / "v.avi", t, x, cam, np.random.default_rng(1))
    got: list[tuple[float, float, int]] = []
    lc = LiveCamera(str(rv.path), (40.0, 30.0), exposure_s=cam.exposure_s)
    assert math.isnan(lc.latest()[0])  # nothing before the thread runs
    with lc:
        end = time.monotonic() + 120.0  # a guard against a hung thread, not a measurement
        while lc.running and time.monotonic() < end:
            x_m, age, i = lc.latest_frame()
            if i >= 0:
                got.append((x_m, age, i))
            time.sleep(1e-3)
        x_m, age, i = lc.latest_frame()  # what the thread published after the last call
        if i >= 0:
            got.append((x_m, age, i))
    # Every frame of the file was read and measured; the loop got the newest of them when it
    # asked (how many depends on how busy the host is, so it is not counted here).
    assert lc.stats.frames == rv.t_s.size and lc.stats.valid == rv.t_s.size
    assert 0 < len(got) == lc.stats.delivered <= rv.t_s.size
    idx = np.array([g[2] for g in got])
    assert np.all(np.diff(idx) > 0)  # newest only, never twice
    assert idx[-1] == rv.t_s.size - 1  # the last frame, once the thread was done
    meas = np.array([g[0] for g in got])
    truth = rv.x_true_m[idx] - rv.x_true_m[0]  # positions relative to where the mark started
    assert np.max(np.abs(meas - truth)) < 3e-4  # within 0.3 mm
    ages = np.array([g[1] for g in got])
    assert np.all(ages >= 0.5 * cam.exposure_s)  # the exposure's middle, at the earliest


@pytest.mark.realtime
def test_latest_never_waits_for_the_tracker(tmp_path, monkeypatch):
    """The loop's call returns while the tracker is busy on a frame: it takes the lock only
    to copy the newest result, never for the measurement."""
    import threading

    from shaketable.rig import live_camera as live

    t = np.arange(0, 0.2, 1e-3)
    cam = ImagerParams()
    rv = render_video(tmp_path / "v.avi", t, 0.01 * t, cam, np.random.default_rng(2))
    busy, release = threading.Event(), threading.Event()
    real_measure = live.measure

    def held_measure(*args, **kwargs):
        busy.set()
        release.wait(60.0)  # a guard: the test releases it at once
        return real_measure(*args, **kwargs)

    monkeypatch.setattr(live, "measure", held_measure)
    with LiveCamera(str(rv.path), (40.0, 30.0), exposure_s=cam.exposure_s) as lc:
        try:
            assert busy.wait(60.0), "the camera thread never started tracking"
            answer: list[tuple[float, float]] = []
            caller = threading.Thread(target=lambda: answer.append(lc.latest()))
            caller.start()
            caller.join(30.0)  # a guard: it returns at once, or the test fails here
            assert answer, "latest() waited for the tracker"
            assert math.isnan(answer[0][0])  # nothing measured yet
        finally:
            release.set()


def test_bad_source_is_a_clear_error(tmp_path):
    with pytest.raises(VisionError, match="cannot be opened"):
        LiveCamera(str(tmp_path / "missing.avi"))
