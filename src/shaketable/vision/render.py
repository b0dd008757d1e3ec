"""Render the camera's view of the table's mark: exact area coverage, motion blur, noise, lighting.

Geometry. Pixel (row r, column c) has its centre at image coordinates (x = c, y = r) and covers
[c - 1/2, c + 1/2] x [r - 1/2, r + 1/2]. The table moves along +x (image columns). At table
position 0 the mark's centre sits at the image centre ((W - 1)/2, (H - 1)/2) plus
``mark_offset_mm``; a table displacement of x metres moves it by x * 1000 / mm_per_px columns.

Physics (see docs/vision.md):

* Coverage. The sensor integrates light over each pixel's area (a box filter), so a pixel's
  value is set by the *fraction of its area* the black mark covers, not by whether its centre
  is inside. An axis-aligned rectangle's coverage is separable: cov(r, c) = cov_y(r) * cov_x(c).
* Motion blur. The sensor also integrates over the exposure time. With the table's position
  sampled during the exposure (1 kHz) and taken piecewise linear between samples, the
  time-averaged coverage of a pixel column by the moving box has a closed form (the time
  integral of a trapezoid-shaped overlap function); the blurred profile is exact, not sampled.
* Lighting. Illumination L(x, y) = gain(t) * (1 + gradient_x * (x - xc)/W + gradient_y *
  (y - yc)/H) times the surface reflectance (white screen, black mark, optional occluder), plus
  a dark offset. gain(t) = gain * (1 + lighting_drift_per_s * t) models a slow lighting change.
* Noise. Gaussian read noise plus shot noise whose variance grows with the signal
  (var = read_noise_dn^2 + shot_noise_dn * signal), then rounding to uint8 with saturation.

Speed: the two coverage profiles are small vectors; one fused Numba kernel composes the image,
the lighting, the noise and the quantisation in a single pass. The Gaussian deviates come from
the caller's Generator as raw 64-bit words, each split into four 16-bit indices into an
inverse-normal-CDF table (deviates within +-4.3 sigma), which is several times faster than
``Generator.standard_normal`` for a full frame and keeps all randomness in the passed Generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit
from scipy.special import ndtri

from shaketable.errors import ConfigError
from shaketable.params import require_finite, require_nonnegative, require_positive, require_range

MM = 1e-3  # m per mm


@dataclass(frozen=True)
class ImagerParams:
    """The rendered camera's imager: sensor size, optics scale on the screen, timing,
    radiometry and noise. (``sensors.camera.CameraParams`` is the loop's statistical camera:
    timing and a noise model; a rendered camera takes its timing from it.)"""

    width_px: int = 640
    height_px: int = 480
    mm_per_px: float = 0.3125  # pixel footprint on the screen (640 px -> 200 mm field)
    fps: float = 30.0
    exposure_s: float = 0.008
    latency_s: float = 0.050  # exposure end to sample available (kept for the loop seam)
    read_noise_dn: float = 1.0  # std of the read noise, digital numbers (0..255)
    shot_noise_dn: float = 0.02  # shot-noise variance per DN of signal (DN^2 / DN)
    gain: float = 1.0  # illumination gain multiplying the reflectances
    offset_dn: float = 0.0  # dark offset added after the illumination
    gradient_x: float = 0.0  # relative illumination change across the image width
    gradient_y: float = 0.0  # relative illumination change across the image height
    lighting_drift_per_s: float = 0.0  # relative gain change per second of video time

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or not 16 <= v <= 8192:
                raise ConfigError(f"{name} = {v!r}: expected an integer in [16, 8192]; fix it")
        require_positive("mm_per_px", self.mm_per_px)
        require_positive("fps", self.fps)
        require_nonnegative("exposure_s", self.exposure_s)
        if self.exposure_s > 1.0 / self.fps:
            raise ConfigError(
                f"exposure_s = {self.exposure_s!r}: longer than the frame period "
                f"1/fps = {1.0 / self.fps:.4g} s; shorten the exposure or lower the fps"
            )
        require_nonnegative("latency_s", self.latency_s)
        require_nonnegative("read_noise_dn", self.read_noise_dn)
        require_nonnegative("shot_noise_dn", self.shot_noise_dn)
        require_positive("gain", self.gain)
        require_range("offset_dn", self.offset_dn, -255.0, 255.0)
        require_range("gradient_x", self.gradient_x, -1.0, 1.0)
        require_range("gradient_y", self.gradient_y, -1.0, 1.0)
        require_finite("lighting_drift_per_s", self.lighting_drift_per_s)

    @property
    def centre_px(self) -> tuple[float, float]:
        """Image centre (x, y) in pixel coordinates."""
        return (self.width_px - 1) / 2.0, (self.height_px - 1) / 2.0


@dataclass(frozen=True)
class Occluder:
    """A rectangle of uniform reflectance in front of the screen, in pixel coordinates.

    (x0, y0) and (x1, y1) are its corners (continuous coordinates, pixel centres at integers);
    ``level_dn`` its brightness under unit gain (255 white paper, 0 a black object).
    """

    x0: float
    y0: float
    x1: float
    y1: float
    level_dn: float = 255.0

    def __post_init__(self) -> None:
        for name in ("x0", "y0", "x1", "y1"):
            require_finite(name, getattr(self, name))
        if not (self.x1 > self.x0 and self.y1 > self.y0):
            raise ConfigError(
                f"occluder corners ({self.x0}, {self.y0}) - ({self.x1}, {self.y1}): expected "
                "x1 > x0 and y1 > y0; fix the corners"
            )
        require_range("level_dn", self.level_dn, 0.0, 255.0)


@dataclass(frozen=True)
class SceneParams:
    """The screen and its mark: sizes in mm (the mark's known size), reflectances in DN."""

    mark_width_mm: float = 40.0  # along x, the direction of motion
    mark_height_mm: float = 30.0
    mark_offset_x_mm: float = 0.0  # mark centre at table zero, from the image centre
    mark_offset_y_mm: float = 0.0
    white_dn: float = 220.0  # screen brightness under unit gain
    black_dn: float = 20.0  # mark brightness under unit gain
    occluder: Occluder | None = None

    def __post_init__(self) -> None:
        require_positive("mark_width_mm", self.mark_width_mm)
        require_positive("mark_height_mm", self.mark_height_mm)
        require_finite("mark_offset_x_mm", self.mark_offset_x_mm)
        require_finite("mark_offset_y_mm", self.mark_offset_y_mm)
        require_range("white_dn", self.white_dn, 0.0, 255.0)
        require_range("black_dn", self.black_dn, 0.0, 255.0)
        if self.white_dn - self.black_dn < 10.0:
            raise ConfigError(
                f"white_dn - black_dn = {self.white_dn - self.black_dn!r}: expected >= 10 DN "
                "of contrast between screen and mark; fix the levels"
            )
        if self.occluder is not None and not isinstance(self.occluder, Occluder):
            raise ConfigError(f"occluder = {self.occluder!r}: expected an Occluder; fix it")


def mark_size_px(camera: ImagerParams, scene: SceneParams) -> tuple[float, float]:
    """The mark's true (width, height) in pixels."""
    return scene.mark_width_mm / camera.mm_per_px, scene.mark_height_mm / camera.mm_per_px


def mark_centre_px(camera: ImagerParams, scene: SceneParams, x_m: float) -> tuple[float, float]:
    """True image position (x, y) of the mark's centre when the table is at ``x_m``."""
    xc, yc = camera.centre_px
    return (
        xc + (scene.mark_offset_x_mm + x_m / MM) / camera.mm_per_px,
        yc + scene.mark_offset_y_mm / camera.mm_per_px,
    )


def mark_out_of_frame(camera: ImagerParams, scene: SceneParams, x_m: np.ndarray) -> str | None:
    """Where the mark leaves the image over the history ``x_m`` (a description), or None when
    it stays whole inside the frame at every instant: a mark cut by the frame's edge, or
    beyond it, films no displacement the measurement could recover."""
    w_px, h_px = mark_size_px(camera, scene)
    with np.errstate(over="ignore", invalid="ignore"):
        lo, hi = float(np.min(x_m)), float(np.max(x_m))
        left = mark_centre_px(camera, scene, lo)[0] - 0.5 * w_px
        right = mark_centre_px(camera, scene, hi)[0] + 0.5 * w_px
        yc = mark_centre_px(camera, scene, 0.0)[1]
    top, bottom = yc - 0.5 * h_px, yc + 0.5 * h_px
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "the displacement is not finite"
    if not (np.isfinite(left) and np.isfinite(right)):
        return f"a displacement of {max(abs(lo), abs(hi)):.4g} m takes the mark beyond any frame"
    if left < 0.0 or right > camera.width_px:
        return (f"the {scene.mark_width_mm:g} mm mark spans columns {left:.4g} to {right:.4g} px "
                f"over the motion ({lo / MM:.4g} to {hi / MM:.4g} mm), beyond the "
                f"{camera.width_px} px frame")
    if top < 0.0 or bottom > camera.height_px:
        return (f"the {scene.mark_height_mm:g} mm mark is {h_px:.4g} px tall, beyond the "
                f"{camera.height_px} px frame")
    return None


# --- coverage profiles ----------------------------------------------------------------------


def box_coverage(n: int, lo: float, hi: float) -> np.ndarray:
    """Fraction of each of ``n`` unit pixels (centres 0..n-1) covered by the interval [lo, hi]."""
    c = np.arange(n, dtype=np.float64)
    return np.clip(np.minimum(hi, c + 0.5) - np.maximum(lo, c - 0.5), 0.0, 1.0)


def _ramp(s: np.ndarray) -> np.ndarray:
    return np.maximum(s, 0.0)


def _ramp_integral(s: np.ndarray) -> np.ndarray:
    m = np.maximum(s, 0.0)
    return 0.5 * m * m


def blurred_box_coverage(n: int, centres: np.ndarray, width: float) -> np.ndarray:
    """Time-averaged coverage of ``n`` unit pixels by a box of ``width`` whose centre moves
    piecewise linearly through ``centres`` (equal time per segment), all in pixels.

    The overlap of pixel [a, b] with a box [u - w/2, u + w/2] is
    R(u + w/2 - a) - R(u + w/2 - b) - R(u - w/2 - a) + R(u - w/2 - b), R the ramp max(s, 0);
    averaged over a linear segment u0 -> u1 each ramp term integrates to a difference of
    Q(s) = max(s, 0)^2 / 2 divided by (u1 - u0). This is exact (no supersampling).
    """
    u = np.asarray(centres, dtype=np.float64).ravel()
    if u.size == 0:
        raise ValueError("centres must hold at least one position")
    c = np.arange(n, dtype=np.float64)[:, None]
    half = 0.5 * width
    if u.size == 1:
        return box_coverage(n, u[0] - half, u[0] + half)
    # only the columns the box can reach during the exposure are nonzero
    lo = max(0, int(np.floor(u.min() - half - 1.0)))
    hi = min(n, int(np.ceil(u.max() + half + 1.0)) + 1)
    out = np.zeros(n)
    if hi <= lo:
        return out
    c = c[lo:hi]
    u0, u1 = u[:-1][None, :], u[1:][None, :]
    du = u1 - u0
    moving = np.abs(du) > 1e-4  # below this the midpoint rule is exact to < 1e-5 px
    safe = np.where(moving, du, 1.0)
    um = 0.5 * (u0 + u1)
    total = np.zeros((c.shape[0], u0.shape[1]))
    for k, sign in ((half + 0.5, 1.0), (half - 0.5, -1.0), (-half + 0.5, -1.0), (-half - 0.5, 1.0)):
        # term: sign * mean over the segment of R(u - c + k)
        lin = (_ramp_integral(u1 - c + k) - _ramp_integral(u0 - c + k)) / safe
        mid = _ramp(um - c + k)
        total += sign * np.where(moving, lin, mid)
    out[lo:hi] = np.clip(total.mean(axis=1), 0.0, 1.0)
    return out


# --- composition kernel -----------------------------------------------------------------------

# Inverse normal CDF at the centres of 65536 equal-probability bins: a 16-bit uniform index
# gives a Gaussian deviate (quantised in probability at 1/65536, tails cut at +-4.3 sigma).
_NORMAL_TABLE = ndtri((np.arange(65536, dtype=np.float64) + 0.5) / 65536.0).astype(np.float32)
_NO_NOISE = np.zeros(0, dtype=np.uint16)


class Coverage(NamedTuple):
    """Per row and per column, the fraction of each pixel the mark and the occluder cover."""

    mark_y: np.ndarray
    mark_x: np.ndarray
    occ_y: np.ndarray
    occ_x: np.ndarray


class Levels(NamedTuple):
    """The frame's grey levels (DN) and lighting."""

    white: float  # the background
    black: float  # the mark
    occ_level: float  # the occluder
    gain: float
    gx: float  # lighting gradient across the columns, relative
    gy: float  # and down the rows
    offset: float


class Noise(NamedTuple):
    """The sensor noise: its std per signal level, 16-bit indices into the normal table."""

    sigma_lut: np.ndarray  # (256,) DN
    idx: np.ndarray  # uint16, one per pixel; empty: no noise
    table: np.ndarray  # _NORMAL_TABLE


@njit(cache=True, fastmath=True)
def _compose(cov: Coverage, lev: Levels, noise: Noise, out: np.ndarray) -> None:
    cov_y, cov_x, occ_y, occ_x = cov
    white, black, occ_level, gain, gx, gy, offset = lev
    sigma_lut, noise_idx, table = noise
    H, W = out.shape
    xc = 0.5 * (W - 1)
    yc = 0.5 * (H - 1)
    use_noise = noise_idx.size > 0
    contrast = white - black
    k = 0
    for r in range(H):
        cy = cov_y[r]
        oy = occ_y[r]
        light_row = gain * (1.0 + gy * (r - yc) / H)
        for c in range(W):
            refl = white - contrast * (cy * cov_x[c])
            o = oy * occ_x[c]
            if o > 0.0:
                refl = o * occ_level + (1.0 - o) * refl
            s = offset + (light_row + gain * gx * (c - xc) / W) * refl
            if use_noise:
                # the noise std depends on the signal; a 1-DN step of the lookup changes it by
                # < 0.5 %, far below what any measurement here can see
                si = int(s)
                si = 0 if si < 0 else (255 if si > 255 else si)
                s += sigma_lut[si] * table[noise_idx[k]]
                k += 1
            v = np.floor(s + 0.5)
            v = 0.0 if v < 0.0 else (255.0 if v > 255.0 else v)
            out[r, c] = np.uint8(v)


def render_frame(
    camera: ImagerParams,
    scene: SceneParams,
    positions_m: np.ndarray | float,
    rng: np.random.Generator | None,
    t_s: float = 0.0,
    occluder: Occluder | None = None,
) -> np.ndarray:
    """One uint8 grayscale frame (height_px, width_px) with the table at ``positions_m``.

    positions_m: the table's position (m) sampled uniformly over the exposure window (e.g. at
    1 kHz); piecewise linear between samples. One value renders a still frame.
    rng: the noise source; None renders a noise-free frame (used for calibration references).
    t_s: the frame's time, for the lighting drift. occluder overrides ``scene.occluder``.
    """
    W, H = camera.width_px, camera.height_px
    pos = np.atleast_1d(np.asarray(positions_m, dtype=np.float64))
    if pos.size == 0 or not np.all(np.isfinite(pos)):
        raise ValueError("positions_m must be a non-empty array of finite positions in metres")
    w_px, h_px = mark_size_px(camera, scene)
    cx, cy = mark_centre_px(camera, scene, 0.0)
    centres = cx + pos / MM / camera.mm_per_px
    cov_x = blurred_box_coverage(W, centres, w_px)
    cov_y = box_coverage(H, cy - 0.5 * h_px, cy + 0.5 * h_px)
    occ = occluder if occluder is not None else scene.occluder
    if occ is None:
        occ_x = np.zeros(W)
        occ_y = np.zeros(H)
        occ_level = 0.0
    else:
        occ_x = box_coverage(W, occ.x0, occ.x1)
        occ_y = box_coverage(H, occ.y0, occ.y1)
        occ_level = occ.level_dn
    gain = camera.gain * max(0.0, 1.0 + camera.lighting_drift_per_s * t_s)
    noisy = rng is not None and (camera.read_noise_dn > 0.0 or camera.shot_noise_dn > 0.0)
    if noisy:
        n_words = (W * H + 3) // 4
        noise_idx = rng.bit_generator.random_raw(n_words).view(np.uint16)
    else:
        noise_idx = _NO_NOISE
    sigma_lut = np.sqrt(camera.read_noise_dn**2 + camera.shot_noise_dn * np.arange(256.0))
    out = np.empty((H, W), dtype=np.uint8)
    levels = Levels(float(scene.white_dn), float(scene.black_dn), float(occ_level), float(gain),
                    float(camera.gradient_x), float(camera.gradient_y), float(camera.offset_dn))
    _compose(Coverage(cov_y, cov_x, occ_y, occ_x), levels,
             Noise(sigma_lut, noise_idx, _NORMAL_TABLE), out)
    return out


def exposure_positions(
    t_s: np.ndarray, x_m: np.ndarray, t_centre_s: float, exposure_s: float, rate_hz: float = 1000.0
) -> np.ndarray:
    """The table's positions over an exposure window centred on ``t_centre_s``, interpolated
    from the history (t_s, x_m) at ``rate_hz`` (at least the window's two ends)."""
    n = max(2, int(np.ceil(exposure_s * rate_hz)) + 1) if exposure_s > 0 else 1
    if n == 1:
        return np.array([np.interp(t_centre_s, t_s, x_m)])
    tt = np.linspace(t_centre_s - 0.5 * exposure_s, t_centre_s + 0.5 * exposure_s, n)
    return np.interp(tt, t_s, x_m)


def frame_times(t_s: np.ndarray, camera: ImagerParams) -> np.ndarray:
    """Exposure-centre times of the frames that fit in the history ``t_s`` (frame k at
    t0 + exposure/2 + k / fps, so that every exposure window lies inside the history)."""
    t0 = float(t_s[0]) + 0.5 * camera.exposure_s
    t1 = float(t_s[-1]) - 0.5 * camera.exposure_s
    if t1 < t0:
        return np.zeros(0)
    n = int(np.floor((t1 - t0) * camera.fps + 1e-9)) + 1
    return t0 + np.arange(n) / camera.fps
