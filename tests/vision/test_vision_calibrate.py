"""Pixel size from the mark's known size."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.errors import VisionError
from shaketable.vision.calibrate import calibrate
from shaketable.vision.render import ImagerParams, Occluder, SceneParams, render_frame


@pytest.mark.parametrize(
    ("mm_per_px", "mark_mm"),
    [(0.3125, (40.0, 30.0)), (0.2731, (40.0, 30.0)), (0.41, (55.0, 35.0)), (0.25, (30.0, 30.0))],
)
def test_pixel_size_is_recovered_within_half_a_percent(mm_per_px, mark_mm):
    cam = ImagerParams(mm_per_px=mm_per_px)
    scene = SceneParams(mark_width_mm=mark_mm[0], mark_height_mm=mark_mm[1],
                        mark_offset_y_mm=0.61)  # fmt: skip
    rng = np.random.default_rng(0)
    # frames taken while the table moves (blur along x) calibrate as well as still ones
    frames = [
        render_frame(cam, scene, x + 0.0008 * np.linspace(0, 1, 9), rng)
        for x in (-0.02, 0.0013, 0.017)
    ]
    cal = calibrate(frames, *mark_mm)
    assert abs(cal.mm_per_px_x / mm_per_px - 1) < 0.005
    assert abs(cal.mm_per_px_y / mm_per_px - 1) < 0.005
    assert abs(cal.mm_per_px / mm_per_px - 1) < 0.005
    assert cal.frames_used == 3
    # one frame is enough too
    one = calibrate(frames[0], *mark_mm)
    assert abs(one.mm_per_px / mm_per_px - 1) < 0.005


def test_occluded_calibration_frames_are_outvoted():
    cam, scene = ImagerParams(), SceneParams()
    rng = np.random.default_rng(1)
    occ = Occluder(300.0, 200.0, 330.0, 300.0, 255.0)
    frames = [render_frame(cam, scene, 0.0, rng, occluder=occ)] + [
        render_frame(cam, scene, 0.001 * k, rng) for k in range(4)
    ]
    cal = calibrate(frames, 40.0, 30.0)
    assert cal.frames_used == 4
    assert abs(cal.mm_per_px / 0.3125 - 1) < 0.005


def test_calibration_errors_name_the_problem():
    cam, scene = ImagerParams(), SceneParams()
    frame = render_frame(cam, scene, 0.0, np.random.default_rng(2))
    with pytest.raises(VisionError, match="does not match the mark size"):
        calibrate(frame, 30.0, 40.0)  # width and height swapped
    with pytest.raises(VisionError, match="positive size"):
        calibrate(frame, 40.0, -30.0)
    with pytest.raises(VisionError, match="no complete mark"):
        calibrate(np.full((480, 640), 200, np.uint8), 40.0, 30.0)
