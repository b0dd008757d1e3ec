"""The camera channel: 30 frames/s, exposure, transport latency.

:class:`CameraChannel` is the seam between the loop and the camera: the runner hands it the
table's true position over one exposure and gets back a measured position (or NaN). The
:class:`ModelCamera` here is the statistical model (exposure average plus noise that grows with
the motion during the exposure, i.e. motion blur); ``shaketable.vision.channel.RenderedCamera``
renders the frames and measures them by image processing instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from shaketable.params import require_nonnegative, require_positive


@dataclass(frozen=True)
class CameraParams:
    fps: float = 30.0
    latency_s: float = 0.050
    exposure_s: float = 0.008
    noise_m: float = 1e-4
    blur_noise_per_m: float = 0.1
    # The realistic twin only: USB cameras drop frames under load and deliver them with a
    # one-sided transport jitter (exponential, this mean); the host stamps a frame on arrival
    # assuming the nominal latency, so the age the filter is given misses the jitter.
    drop_probability: float = 0.01
    latency_jitter_s: float = 0.004

    def __post_init__(self) -> None:
        from shaketable.params import require_range

        require_range("camera.drop_probability", self.drop_probability, 0.0, 0.9)
        require_nonnegative("camera.latency_jitter_s", self.latency_jitter_s)
        require_positive("camera.fps", self.fps)
        require_nonnegative("camera.latency_s", self.latency_s)
        require_positive("camera.exposure_s", self.exposure_s)
        require_nonnegative("camera.noise_m", self.noise_m)
        require_nonnegative("camera.blur_noise_per_m", self.blur_noise_per_m)
        if self.exposure_s > 1.0 / self.fps:
            from shaketable.errors import ConfigError

            raise ConfigError(
                f"camera.exposure_s = {self.exposure_s}: expected at most the frame period "
                f"{1.0 / self.fps:.4f} s; fix the value"
            )


@runtime_checkable
class CameraChannel(Protocol):
    fps: float
    latency_s: float
    exposure_s: float

    def measure(self, positions_m: np.ndarray, rng: np.random.Generator) -> float:
        """Measured position (m) from the true positions over the exposure, or NaN."""
        ...


class ModelCamera:
    """Statistical camera: the exposure-average position plus Gaussian noise."""

    def __init__(self, params: CameraParams) -> None:
        self.params = params
        self.fps = params.fps
        self.latency_s = params.latency_s
        self.exposure_s = params.exposure_s

    def measure(self, positions_m: np.ndarray, rng: np.random.Generator) -> float:
        # Once per frame from Python: array methods instead of NumPy's module-level wrappers
        # (the same values: a non-finite position makes the mean non-finite, ptp is max - min).
        if positions_m.size == 0:
            return float("nan")
        mean = float(positions_m.mean())
        if not math.isfinite(mean):
            return float("nan")
        travel = float(positions_m.max() - positions_m.min())
        sigma = float(np.hypot(self.params.noise_m, self.params.blur_noise_per_m * travel))
        return mean + sigma * rng.standard_normal()

    def variance_m2(self) -> float:
        return self.params.noise_m**2
