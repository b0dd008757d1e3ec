"""The renderer: exact coverage, exact motion blur, seeded noise, validated parameters."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.vision.render import (
    ImagerParams,
    Occluder,
    SceneParams,
    blurred_box_coverage,
    box_coverage,
    exposure_positions,
    frame_times,
    mark_size_px,
    render_frame,
)


def test_box_coverage_is_exact_area():
    cov = box_coverage(50, 10.3, 27.9)
    assert cov.sum() == pytest.approx(27.9 - 10.3, abs=1e-12)
    assert cov[10] == pytest.approx(0.2)  # pixel 10 covers [9.5, 10.5]; [10.3, 10.5] covered
    assert cov[28] == pytest.approx(0.4)  # [27.5, 27.9]
    assert cov[15] == 1.0 and cov[5] == 0.0


def test_blurred_coverage_matches_dense_time_sampling():
    centres = np.array([100.2, 103.7, 104.1, 110.9])  # piecewise-linear path, with a slow part
    exact = blurred_box_coverage(300, centres, 40.0)
    # brute force: the box at many instants along the same piecewise-linear path
    s = np.linspace(0.0, 3.0, 30001)
    path = np.interp(s, [0.0, 1.0, 2.0, 3.0], centres)
    brute = np.mean([box_coverage(300, u - 20.0, u + 20.0) for u in path[::3]], axis=0)
    assert np.abs(exact - brute).max() < 1e-3
    # blur moves mass, it keeps the area and puts the centroid at the mean position in time
    assert exact.sum() == pytest.approx(40.0, abs=1e-9)
    seg_means = 0.5 * (centres[:-1] + centres[1:])
    assert np.dot(np.arange(300), exact) / exact.sum() == pytest.approx(seg_means.mean(), abs=2e-3)


def test_blurred_coverage_of_a_still_box_is_the_box():
    a = blurred_box_coverage(200, np.array([50.3, 50.3, 50.3]), 21.0)
    b = box_coverage(200, 50.3 - 10.5, 50.3 + 10.5)
    assert np.abs(a - b).max() < 1e-9


def test_noise_free_frame_encodes_the_coverage():
    cam, scene = ImagerParams(read_noise_dn=0.0, shot_noise_dn=0.0), SceneParams()
    f = render_frame(cam, scene, 0.0123, None)
    assert f.dtype == np.uint8 and f.shape == (480, 640)
    d = (scene.white_dn - f.astype(float)) / (scene.white_dn - scene.black_dn)
    w, h = mark_size_px(cam, scene)
    # rounding to integers costs at most 0.5 DN per edge pixel
    assert d.sum() == pytest.approx(w * h, rel=2e-3)


def test_noise_is_seeded_and_has_the_modelled_std():
    cam, scene = ImagerParams(read_noise_dn=2.0, shot_noise_dn=0.05), SceneParams()
    a = render_frame(cam, scene, 0.0, np.random.default_rng(7))
    b = render_frame(cam, scene, 0.0, np.random.default_rng(7))
    c = render_frame(cam, scene, 0.0, np.random.default_rng(8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    patch = a[:100, :100].astype(float)  # background only
    expected = np.sqrt(2.0**2 + 0.05 * scene.white_dn)
    assert patch.std() == pytest.approx(expected, rel=0.05)
    assert patch.mean() == pytest.approx(scene.white_dn, abs=0.1)


def test_lighting_gain_gradient_and_drift():
    scene = SceneParams()
    f = render_frame(ImagerParams(gain=0.5, gradient_x=0.2, read_noise_dn=0), scene, 0.0, None)
    left, right = f[10, 0], f[10, 639]
    assert left == pytest.approx(110 * (1 - 0.1), abs=1) and right == pytest.approx(
        110 * (1 + 0.1), abs=1
    )
    drift = ImagerParams(lighting_drift_per_s=-0.5, read_noise_dn=0, shot_noise_dn=0)
    g = render_frame(drift, scene, 0.0, None, t_s=1.0)
    assert g[10, 10] == 110


def test_occluder_covers_its_rectangle():
    occ = Occluder(300.0, 220.0, 340.5, 260.0, level_dn=255.0)
    f = render_frame(ImagerParams(read_noise_dn=0, shot_noise_dn=0), SceneParams(), 0.0, None,
                     occluder=occ)  # fmt: skip
    # pixel c covers [c - 1/2, c + 1/2]: 300 is half covered, 301..340 fully, 341 not at all
    assert f[240, 320] == 255 and f[240, 301] == 255 and f[240, 340] == 255
    assert f[240, 299] == 20 and f[240, 341] == 20
    assert f[240, 300] == 138  # (20 + 255) / 2 rounded


@pytest.mark.parametrize(
    "kwargs",
    [
        {"mm_per_px": -1.0},
        {"width_px": 10},
        {"fps": 30.0, "exposure_s": 0.05},
        {"gradient_x": 2.0},
        {"gain": float("nan")},
    ],
)
def test_camera_params_are_validated(kwargs):
    with pytest.raises(ConfigError):
        ImagerParams(**kwargs)


def test_scene_and_occluder_are_validated():
    with pytest.raises(ConfigError):
        SceneParams(white_dn=100.0, black_dn=95.0)
    with pytest.raises(ConfigError):
        SceneParams(mark_width_mm=0.0)
    with pytest.raises(ConfigError):
        Occluder(10.0, 10.0, 5.0, 20.0)


def test_frame_times_keep_every_exposure_inside_the_history():
    cam = ImagerParams(fps=30.0, exposure_s=0.008)
    t = np.arange(0.0, 1.0001, 1e-3)
    times = frame_times(t, cam)
    assert times[0] == pytest.approx(0.004)
    assert times[-1] + 0.004 <= t[-1] + 1e-12
    assert np.allclose(np.diff(times), 1 / 30)
    pos = exposure_positions(t, 2.0 * t, 0.5, 0.008)
    assert pos.size == 9 and pos.mean() == pytest.approx(1.0)
