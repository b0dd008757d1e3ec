"""RenderedCamera: the CameraChannel seam of docs/architecture.md."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.params import read_toml
from shaketable.sensors.camera import CameraChannel
from shaketable.sensors.camera import CameraParams as ModelCameraParams
from shaketable.vision.channel import RenderedCamera


def table_camera_section() -> dict:
    path = resources.files("shaketable") / "data" / "table.toml"
    return read_toml(str(path))["camera"]


def test_built_from_the_table_toml_camera_section():
    section = table_camera_section()
    cam = RenderedCamera.from_config(section)
    assert isinstance(cam, CameraChannel)
    assert cam.fps == section["fps"]
    assert cam.latency_s == section["latency_s"]
    assert cam.exposure_s == section["exposure_s"]
    assert cam.calibration.mm_per_px == pytest.approx(0.3125, rel=1e-4)
    same = RenderedCamera.from_camera_params(ModelCameraParams(**section))
    assert (same.fps, same.latency_s, same.exposure_s) == (cam.fps, cam.latency_s, cam.exposure_s)


def test_measures_the_exposure_mean_position_in_metres():
    cam = RenderedCamera.from_config(table_camera_section())
    rng = np.random.default_rng(0)
    errs = []
    for k in range(45):
        t = k / 30.0 + np.arange(9) * 1e-3  # 1 kHz samples over the 8 ms exposure
        pos = 0.04 * np.sin(2 * np.pi * 0.8 * t) + 0.003 * np.sin(2 * np.pi * 7.0 * t)
        errs.append(cam.measure(pos, rng) - 0.5 * (pos[:-1] + pos[1:]).mean())
    rms = float(np.sqrt(np.mean(np.square(errs))))
    assert rms < 0.05 * 0.3125e-3  # 0.05 px
    # the variance it advertises to an estimator is not smaller than what it does
    assert cam.variance_m2() >= rms**2
    assert RenderedCamera(method="paper").variance_m2() > cam.variance_m2()
    assert cam.frames == 45 and cam.last is not None and cam.last.valid


@pytest.mark.parametrize("method", ["paper", "subpixel"])
def test_lost_mark_gives_nan_with_a_reason(method):
    cam = RenderedCamera(method=method)
    x = cam.measure(np.full(9, 0.085), np.random.default_rng(1))  # mark past the image edge
    assert np.isnan(x)
    assert "border" in cam.last.reason
    assert np.isfinite(cam.measure(np.zeros(9), np.random.default_rng(1)))


def test_same_seed_same_measurements():
    def run(seed):
        cam = RenderedCamera()
        rng = np.random.default_rng(seed)
        return [cam.measure(np.full(9, 0.001 * k), rng) for k in range(5)]

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_bad_configuration_is_rejected():
    with pytest.raises(ConfigError, match="unknown configuration key"):
        RenderedCamera.from_config({"fps": 30.0, "fsp": 30.0})
    with pytest.raises(ConfigError, match="unknown render key"):
        RenderedCamera.from_config({}, {"lens": {}})
    with pytest.raises(ConfigError, match="exposure_s"):
        RenderedCamera.from_config({"fps": 100.0, "exposure_s": 0.02})
    with pytest.raises(ConfigError, match="method"):
        RenderedCamera(method="hough")
    with pytest.raises(ConfigError, match="not measurable"):
        RenderedCamera.from_config({}, {"scene": {"mark_offset_x_mm": 95.0}})
