"""The three sensors' measurement noise variances, the filters' R vector:
[linear encoder m^2, camera m^2, accelerometer (m/s^2)^2].

Encoder: quantisation, resolution^2 / 12. Camera: its noise std squared (or its channel's own
figure). Accelerometer: white noise through the first-order output filter plus the DAQ's
LSB^2 / 12, at zero motor current (the EMI term that grows with current is the adaptive
filters' business).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["measurement_variances"]


def measurement_variances(linear_encoder: Any, camera: Any, accelerometer: Any,
                          camera_variance_m2: float | None = None) -> np.ndarray:
    """R = [encoder, camera, accelerometer] variances from the sensors' parameters.

    Parameters
    ----------
    linear_encoder : LinearEncoderParams
        Its ``variance_m2`` (resolution^2 / 12).
    camera : CameraParams
        Its ``noise_m``, squared, unless ``camera_variance_m2`` is given.
    accelerometer : AccelerometerParams
        Its ``noise_variance_m2_s4(0.0)``.
    camera_variance_m2 : float, optional
        The camera channel's own variance (a rendered camera measured by image processing
        states its own, far below the statistical model's).

    Returns
    -------
    ndarray, shape (3,)
        [m^2, m^2, (m/s^2)^2].
    """
    cam = float(camera.noise_m) ** 2 if camera_variance_m2 is None else float(camera_variance_m2)
    return np.array([float(linear_encoder.variance_m2), cam,
                     float(accelerometer.noise_variance_m2_s4(0.0))])
