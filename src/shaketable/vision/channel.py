"""The loop's camera seam: render each frame from the table's true motion and measure it.

:class:`RenderedCamera` implements the ``CameraChannel`` protocol of docs/architecture.md with
the same code that measures real video, so the closed loop sees the errors image processing
really makes (quantisation, blur, noise, lighting, lost frames) instead of a noise model.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from shaketable.errors import ConfigError, VisionError
from shaketable.params import from_mapping
from shaketable.vision.calibrate import Calibration, calibrate
from shaketable.vision.render import MM, ImagerParams, SceneParams, render_frame
from shaketable.vision.track import METHODS, Measurement

# Nominal RMS error per method in px (benchmarks/bench_vision.py, docs/vision.md): the paper's
# whole-pixel thresholding is a uniform quantisation, 1/sqrt(12) px; the sub-pixel centroid
# measures 0.006-0.03 px from moderate to heavy noise, 0.02 px is a fair middle.
NOMINAL_RMS_PX = {"paper": 1.0 / 12**0.5, "subpixel": 0.02}

# keys of the [camera] section used by the noise-model camera only; ignored here
# The realistic twin's frame drops and jitter are scheduled by the runner, not by the channel.
_MODEL_ONLY_KEYS = frozenset({"noise_m", "blur_noise_per_m", "drop_probability",
                              "latency_jitter_s"})
_TIMING_KEYS = frozenset({"fps", "latency_s", "exposure_s"})


class RenderedCamera:
    """A camera channel that renders a frame over the exposure and measures it.

    Attributes (the CameraChannel protocol): ``fps``, ``latency_s``, ``exposure_s``.
    ``calibration`` holds the mm/px found at construction, ``zero_px`` the mark's centre with
    the table at 0 (both from a noise-free still frame, as a real set-up is calibrated with the
    table at rest, averaging enough frames that noise does not matter). ``last`` is the last
    frame's :class:`Measurement` (its ``reason`` says why a sample was NaN).
    """

    def __init__(
        self,
        camera: ImagerParams | None = None,
        scene: SceneParams | None = None,
        method: str = "subpixel",
    ) -> None:
        if method not in METHODS:
            raise ConfigError(f"camera method {method!r}: expected one of {sorted(METHODS)}")
        self.camera = camera if camera is not None else ImagerParams()
        self.scene = scene if scene is not None else SceneParams()
        self.method = method
        self.fps = self.camera.fps
        self.latency_s = self.camera.latency_s
        self.exposure_s = self.camera.exposure_s
        self._measure = METHODS[method]
        ref = render_frame(self.camera, self.scene, 0.0, None)
        try:
            self.calibration: Calibration = calibrate(
                ref, self.scene.mark_width_mm, self.scene.mark_height_mm
            )
        except VisionError as exc:
            raise ConfigError(
                f"the rendered mark at table zero is not measurable ({exc}); fix the "
                "camera/scene parameters (mark size, offset, field of view)"
            ) from None
        m0 = self._measure(ref, expected_px=self.calibration.expected_px)
        if not m0.valid:
            raise ConfigError(
                f"the rendered mark at table zero is not measurable ({m0.reason}); fix the "
                "camera/scene parameters (mark size, offset, field of view)"
            )
        self.zero_px = (m0.x_px, m0.y_px)
        self.frames = 0
        self.last: Measurement | None = None

    @classmethod
    def from_config(
        cls,
        camera_section: Mapping[str, Any],
        render: Mapping[str, Any] | None = None,
        method: str = "subpixel",
    ) -> RenderedCamera:
        """Build from the [camera] TOML section (fps, latency_s, exposure_s; the noise-model
        keys noise_m and blur_noise_per_m are ignored) and optional render parameters
        ``{"camera": {ImagerParams keys}, "scene": {SceneParams keys}}``."""
        unknown = sorted(set(camera_section) - _TIMING_KEYS - _MODEL_ONLY_KEYS)
        if unknown:
            raise ConfigError(
                f"unknown configuration key {unknown[0]!r} in [camera]; valid keys: "
                f"{', '.join(sorted(_TIMING_KEYS | _MODEL_ONLY_KEYS))}"
            )
        render = dict(render or {})
        bad = sorted(set(render) - {"camera", "scene"})
        if bad:
            raise ConfigError(f"unknown render key {bad[0]!r}; valid keys: camera, scene")
        cam = from_mapping(ImagerParams, render.get("camera", {}), "camera.render.camera")
        timing = {k: float(camera_section[k]) for k in _TIMING_KEYS if k in camera_section}
        cam = replace(cam, **timing)
        scene = from_mapping(SceneParams, render.get("scene", {}), "camera.render.scene")
        return cls(cam, scene, method)

    @classmethod
    def from_camera_params(
        cls,
        params: Any,
        render: Mapping[str, Any] | None = None,
        method: str = "subpixel",
    ) -> RenderedCamera:
        """Build from ``shaketable.sensors.camera.CameraParams`` (or anything with ``fps``,
        ``latency_s`` and ``exposure_s``); render parameters as in :meth:`from_config`."""
        section = {k: getattr(params, k) for k in _TIMING_KEYS}
        return cls.from_config(section, render, method)

    def variance_m2(self) -> float:
        """The measurement variance (m^2) an estimator should assume for this camera: the
        method's nominal RMS error in px times the calibrated pixel size (like
        ``ModelCamera.variance_m2``)."""
        return (NOMINAL_RMS_PX[self.method] * self.calibration.mm_per_px_x * MM) ** 2

    def measure(self, positions_m: np.ndarray, rng: np.random.Generator) -> float:
        """Render the frame blurred over ``positions_m`` (the table's true position at 1 kHz
        over the exposure window, m), measure it; the position in m or NaN if invalid."""
        t_s = self.frames / self.fps
        self.frames += 1
        frame = render_frame(self.camera, self.scene, positions_m, rng, t_s=t_s)
        m = self._measure(frame, expected_px=self.calibration.expected_px)
        self.last = m
        if not m.valid:
            return math.nan
        return (m.x_px - self.zero_px[0]) * self.calibration.mm_per_px_x * MM
