"""The two trackers on rendered frames with known motion: accuracy, and flagging bad frames."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from shaketable.vision.render import (
    ImagerParams,
    Occluder,
    SceneParams,
    mark_centre_px,
    mark_size_px,
    render_frame,
)
from shaketable.vision.track import measure, measure_paper, measure_subpixel, processed_lines

SCENE = SceneParams(mark_offset_y_mm=0.77)  # y centre off the pixel grid, so y is tested too


def sequence(cam: ImagerParams, speed_m_s: float, n: int = 60, seed: int = 1):
    """n frames at random positions in +-60 mm (y +-5 mm), each moving at ``speed_m_s`` during the
    exposure; returns frames and the true centres (px) of the exposure-mean positions."""
    rng = np.random.default_rng(seed)
    frames, truth = [], []
    for _ in range(n):
        x0 = rng.uniform(-0.06, 0.06)
        # the mark's height on the screen varies too, so y is tested at all sub-pixel phases
        scene = replace(SCENE, mark_offset_y_mm=rng.uniform(-5.0, 5.0))
        if cam.exposure_s > 0:
            pos = x0 + speed_m_s * np.linspace(0.0, cam.exposure_s, 9)
        else:
            pos = np.array([x0])
        frames.append(render_frame(cam, scene, pos, rng))
        truth.append(mark_centre_px(cam, scene, float(pos.mean())))
    return frames, np.array(truth)


def rms_errors(frames, truth, fn, expected):
    got = []
    for f in frames:
        m = fn(f, expected_px=expected)
        assert m.valid, m.reason
        got.append((m.x_px, m.y_px))
    err = np.array(got) - truth
    return np.sqrt(np.mean(err**2, axis=0))


def test_processed_lines_follow_eq24():
    # c * j / n for j = 1..8; j = n is one past the last column, clamped
    assert processed_lines(640).tolist() == [80, 160, 240, 320, 400, 480, 560, 639]
    assert processed_lines(480).tolist() == [60, 120, 180, 240, 300, 360, 420, 479]


def test_accuracy_without_blur_moderate_noise():
    cam = ImagerParams(exposure_s=0.0, read_noise_dn=1.5, shot_noise_dn=0.02)
    frames, truth = sequence(cam, 0.0)
    exp = mark_size_px(cam, SCENE)
    paper = rms_errors(frames, truth, measure_paper, exp)
    sub = rms_errors(frames, truth, measure_subpixel, exp)
    assert paper.max() < 0.5  # whole-pixel thresholding: about 0.3 px RMS
    assert paper.max() > 0.05  # ... and it really is quantised (the comparison means something)
    assert sub.max() < 0.05
    assert sub.max() < paper.max() / 10


@pytest.mark.parametrize("speed_m_s", [0.1, 0.4])  # the table's limit, and 4x beyond it
def test_accuracy_with_motion_blur(speed_m_s):
    cam = ImagerParams(exposure_s=0.008)
    frames, truth = sequence(cam, speed_m_s, n=40, seed=2)
    exp = mark_size_px(cam, SCENE)
    assert rms_errors(frames, truth, measure_paper, exp).max() < 0.5
    # blur is a convolution: the centroid is the exposure-mean position, still sub-pixel exact
    assert rms_errors(frames, truth, measure_subpixel, exp).max() < 0.05


def test_accuracy_with_heavy_noise():
    cam = ImagerParams(read_noise_dn=6.0, shot_noise_dn=0.1)
    frames, truth = sequence(cam, 0.05, n=40, seed=3)
    exp = mark_size_px(cam, SCENE)
    assert rms_errors(frames, truth, measure_subpixel, exp).max() < 0.05
    assert rms_errors(frames, truth, measure_paper, exp).max() < 0.5


def test_size_is_measured_sub_pixel():
    cam = ImagerParams()
    frames, _ = sequence(cam, 0.1, n=10)
    w, h = mark_size_px(cam, SCENE)
    for f in frames:
        m = measure_subpixel(f)
        assert m.width_px == pytest.approx(w, abs=0.05)
        assert m.height_px == pytest.approx(h, abs=0.05)


CAM = ImagerParams()
XC, YC = mark_centre_px(CAM, SCENE, 0.0)
OCCLUDERS = {
    "white strip through the mark": Occluder(XC - 20, YC - 80, XC - 14, YC + 80, 255.0),
    "white corner": Occluder(XC - 80, YC - 80, XC - 40, YC - 30, 230.0),
    "black object overlapping an end": Occluder(XC + 50, YC - 10, XC + 95, YC + 10, 10.0),
    "grey band over the lower half": Occluder(XC - 90, YC + 5, XC + 90, YC + 60, 120.0),
    "black object elsewhere in view": Occluder(20.0, 20.0, 60.0, 60.0, 15.0),
    "thin white line across": Occluder(XC - 90, YC - 1.0, XC + 90, YC + 1.5, 240.0),
}


@pytest.mark.parametrize("name", sorted(OCCLUDERS))
def test_occluded_frames_are_flagged_not_measured(name):
    rng = np.random.default_rng(4)
    frame = render_frame(CAM, SCENE, 0.0, rng, occluder=OCCLUDERS[name])
    exp = mark_size_px(CAM, SCENE)
    m = measure_subpixel(frame, expected_px=exp)
    assert not m.valid and np.isnan(m.x_px) and np.isnan(m.y_px) and m.reason
    # the paper's method skips the lines that miss the mark's size: flagged, or still right
    p = measure_paper(frame, expected_px=exp)
    if p.valid:
        assert abs(p.x_px - XC) < 0.75 and abs(p.y_px - YC) < 0.75
    else:
        assert np.isnan(p.x_px) and p.reason


def test_big_occlusions_are_flagged_by_the_paper_method_too():
    exp = mark_size_px(CAM, SCENE)
    for name in ("white strip through the mark", "black object overlapping an end",
                 "black object elsewhere in view"):  # fmt: skip
        frame = render_frame(CAM, SCENE, 0.0, np.random.default_rng(5), occluder=OCCLUDERS[name])
        assert not measure_paper(frame, expected_px=exp).valid, name


@pytest.mark.parametrize("method", ["paper", "subpixel"])
def test_frames_without_a_mark_are_flagged(method):
    rng = np.random.default_rng(6)
    blank = render_frame(CAM, SCENE, 0.5, rng)  # the mark far outside the field of view
    white = np.full((480, 640), 230, np.uint8)
    black = np.full((480, 640), 5, np.uint8)
    for frame in (blank, white, black):
        m = measure(frame, method, expected_px=mark_size_px(CAM, SCENE))
        assert not m.valid and "no mark" in m.reason and np.isnan(m.x_px)


@pytest.mark.parametrize("method", ["paper", "subpixel"])
@pytest.mark.parametrize("x_m", [-0.085, -0.081, 0.0802, 0.09])
def test_cut_marks_are_flagged(method, x_m):
    frame = render_frame(CAM, SCENE, x_m, np.random.default_rng(7))
    m = measure(frame, method, expected_px=mark_size_px(CAM, SCENE))
    assert not m.valid and "border" in m.reason


@pytest.mark.parametrize("method", ["paper", "subpixel"])
def test_mark_cut_at_the_top_is_flagged(method):
    scene = replace(SCENE, mark_offset_y_mm=-70.0)
    frame = render_frame(CAM, scene, 0.0, np.random.default_rng(8))
    m = measure(frame, method, expected_px=mark_size_px(CAM, scene))
    assert not m.valid and "border" in m.reason


@pytest.mark.parametrize("method", ["paper", "subpixel"])
def test_wrong_mark_size_is_flagged(method):
    big = replace(SCENE, mark_width_mm=46.0)
    frame = render_frame(CAM, big, 0.0, np.random.default_rng(9))
    m = measure(frame, method, expected_px=mark_size_px(CAM, SCENE))
    assert not m.valid and m.reason


LIGHTING = {
    "dim": ImagerParams(gain=0.45),
    "bright, saturating": ImagerParams(gain=1.2),
    "gradient": ImagerParams(gradient_x=0.4, gradient_y=-0.3),
    "dim, offset and gradient": ImagerParams(gain=0.6, offset_dn=30.0, gradient_x=-0.5),
}


@pytest.mark.parametrize("name", sorted(LIGHTING))
def test_lighting_changes_are_handled(name):
    cam = LIGHTING[name]
    frames, truth = sequence(cam, 0.05, n=20, seed=10)
    exp = mark_size_px(cam, SCENE)
    assert rms_errors(frames, truth, measure_paper, exp).max() < 0.5
    assert rms_errors(frames, truth, measure_subpixel, exp).max() < 0.05


def test_a_fixed_threshold_fails_safe_in_dim_light():
    # the paper's fixed threshold, set for normal light, sees the whole dim screen as dark;
    # the frame is flagged rather than measured, and Otsu's threshold measures it
    frame = render_frame(LIGHTING["dim"], SCENE, 0.01, np.random.default_rng(11))
    exp = mark_size_px(CAM, SCENE)
    fixed = measure_paper(frame, expected_px=exp, threshold=120.0)
    assert not fixed.valid and np.isnan(fixed.x_px)
    assert measure_paper(frame, expected_px=exp).valid


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="method"):
        measure(np.zeros((10, 10), np.uint8), "hough")
