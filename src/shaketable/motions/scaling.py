"""Scale a reference to fit the table's envelope: stroke (with margin), velocity, acceleration,
drive current.

Amplitude scaling by a factor k multiplies x, v and a alike, so for the kinematic limits the
largest admissible factor is simply ``limit / peak`` for each, and the smallest of those binds.
The drive current is not linear in k (Coulomb friction is there at any speed), so when the
envelope has a ``current_model`` the factor is found by bisection on ``peak |I(k a, k v)|``.

Time scaling by similitude (:func:`compress_time`): compressing time by ``lambda`` at an
unchanged displacement multiplies velocities by ``lambda`` and accelerations by ``lambda^2``
(a length-scale model at 1/lambda^2 under gravity similitude uses exactly this).
"""

from __future__ import annotations

import importlib.resources
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from shaketable.errors import ConfigError, LimitError
from shaketable.motions.processing import Reference
from shaketable.params import from_mapping, require_positive, require_range
from shaketable.units import G

__all__ = [
    "LIMITS",
    "Envelope",
    "ScaleFit",
    "apply",
    "check",
    "compress_time",
    "default_envelope",
    "fit_scale",
    "peaks",
]

CurrentModel = Callable[[np.ndarray, np.ndarray], np.ndarray]

# Order in which limits are checked and reported, with their units.
LIMITS: dict[str, str] = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s^2", "current": "A"}

# Relative slack that keeps k * peak <= limit despite rounding in k = limit / peak.
_SAFETY = 1.0 - 1e-9
_BISECT_RTOL = 1e-6


@dataclass(frozen=True)
class Envelope:
    """What the table can do.

    Attributes
    ----------
    stroke_m : float
        The stroke between the limit switches (peak |x| allowed before the margin).
    stroke_margin : float
        The fraction of the stroke a reference may use (the rest is for the tracking error
        before the limit switches trip).
    max_velocity_m_s, max_acceleration_m_s2 : float
        The peak velocity and acceleration.
    max_current_a : float
        The drive's current limit.
    current_model : callable, optional
        ``current_model(a_m_s2, v_m_s) -> current_a``: the drive current needed to follow the
        acceleration and velocity series (friction included); None skips the current limit.
    """

    stroke_m: float = 0.090
    stroke_margin: float = 0.8
    max_velocity_m_s: float = 0.100
    max_acceleration_m_s2: float = 2.0 * G
    max_current_a: float = 10.0
    current_model: CurrentModel | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        require_positive("stroke_m", self.stroke_m)
        require_range("stroke_margin", self.stroke_margin, 1e-6, 1.0)
        require_positive("max_velocity_m_s", self.max_velocity_m_s)
        require_positive("max_acceleration_m_s2", self.max_acceleration_m_s2)
        require_positive("max_current_a", self.max_current_a)
        if self.current_model is not None and not callable(self.current_model):
            raise ConfigError(
                f"current_model = {self.current_model!r}: expected a function (a, v) -> current "
                "or None; fix the value"
            )

    def limits(self) -> dict[str, float]:
        """The limit on each peak: usable stroke, velocity, acceleration (and current)."""
        out = {
            "stroke": self.stroke_m * self.stroke_margin,
            "velocity": self.max_velocity_m_s,
            "acceleration": self.max_acceleration_m_s2,
        }
        if self.current_model is not None:
            out["current"] = self.max_current_a
        return out


@dataclass(frozen=True)
class ScaleFit:
    """The fitted amplitude factor, the limit that binds, and the peaks at that factor.

    Attributes
    ----------
    factor : float
        The largest amplitude factor for which every limit holds.
    binding_limit : str
        The limit reached at that factor: stroke, velocity, acceleration or current.
    peaks : dict of str to float
        Peak |x|, |v|, |a| (and |I|) of the reference scaled by ``factor``.
    limits : dict of str to float
        Each limit (:meth:`Envelope.limits`).
    """

    factor: float
    binding_limit: str
    peaks: dict[str, float]  # peak |x|, |v|, |a| (and |I|) of the reference scaled by factor
    limits: dict[str, float]

    def utilisation(self) -> dict[str, float]:
        """Peak over limit for each limit at the fitted factor (1.0 for the binding one)."""
        return {k: self.peaks[k] / self.limits[k] for k in self.limits}

    def as_dict(self) -> dict[str, Any]:
        return {
            "factor": self.factor,
            "binding_limit": self.binding_limit,
            "peaks": dict(self.peaks),
            "limits": dict(self.limits),
            "utilisation": self.utilisation(),
        }


def default_envelope(current_model: CurrentModel | None = None) -> Envelope:
    """The envelope of the default table.

    Parameters
    ----------
    current_model : callable, optional
        ``current_model(a_m_s2, v_m_s) -> current_a``; None skips the current limit.

    Returns
    -------
    Envelope
        ``[limits]`` and ``[drive].current_limit_a`` of the package's ``data/table.toml``
        (read strictly: an unknown key in [limits] is an error).
    """
    res = importlib.resources.files("shaketable").joinpath("data/table.toml")
    with res.open("rb") as fh:
        table = tomllib.load(fh)
    env = from_mapping(Envelope, table.get("limits", {}), "limits")
    current = table.get("drive", {}).get("current_limit_a", env.max_current_a)
    return replace(env, max_current_a=float(current), current_model=current_model)


def _current_peak(model: CurrentModel, ref: Reference, k: float) -> float:
    cur = np.asarray(model(k * ref.a_m_s2, k * ref.v_m_s), dtype=np.float64)
    if cur.shape != ref.a_m_s2.shape:
        raise ConfigError(
            f"current_model returned shape {cur.shape} for series of shape {ref.a_m_s2.shape}: "
            "expected one current per sample; fix the model"
        )
    if not np.all(np.isfinite(cur)):
        raise ConfigError(
            "current_model returned non-finite currents: expected finite values; fix the model"
        )
    return float(np.max(np.abs(cur)))


def peaks(ref: Reference, envelope: Envelope, factor: float = 1.0) -> dict[str, float]:
    """Peak |x| (m), |v| (m/s), |a| (m/s^2) and, with a current model, |I| (A) of
    ``factor * ref``."""
    out = {
        "stroke": factor * ref.pgd_m,
        "velocity": factor * ref.pgv_m_s,
        "acceleration": factor * ref.pga_m_s2,
    }
    if envelope.current_model is not None:
        out["current"] = _current_peak(envelope.current_model, ref, factor)
    return out


def fit_scale(ref: Reference, envelope: Envelope) -> ScaleFit:
    """The largest amplitude factor for which every limit of ``envelope`` holds.

    Parameters
    ----------
    ref : Reference
        The reference at amplitude 1.
    envelope : Envelope
        The table's limits.

    Returns
    -------
    ScaleFit
        The factor, the binding limit and the peaks at that factor.

    Raises
    ------
    LimitError
        No positive factor fits: a motionless reference, or a current model whose current at
        vanishing amplitude (friction alone) exceeds the limit.
    """
    limits = envelope.limits()
    unit = peaks(ref, envelope, 1.0)
    kin = {
        k: limits[k] / unit[k] if unit[k] > 0 else math.inf
        for k in ("stroke", "velocity", "acceleration")
    }
    binding = min(kin, key=lambda k: kin[k])
    factor = kin[binding]
    if not math.isfinite(factor):
        raise LimitError(
            f"reference {ref.name!r} has no motion (peak displacement, velocity and acceleration "
            "are all 0), so no scale factor fits; check the record"
        )
    factor *= _SAFETY

    model = envelope.current_model
    if model is not None:
        i_max = limits["current"]
        # Friction alone: the current to slide at a tenth of the velocity limit with no
        # acceleration (well above any friction smoothing scale). If that exceeds the limit the
        # table cannot follow any useful motion, however small the scale.
        v_probe = np.array([-0.1, 0.1]) * envelope.max_velocity_m_s
        i_fric = float(np.max(np.abs(np.asarray(model(np.zeros(2), v_probe), dtype=float))))
        if not i_fric <= i_max:
            raise LimitError(
                f"friction alone needs {i_fric:.3g} A to slide the table at "
                f"{v_probe[1]:.3g} m/s, above the current limit {i_max:g} A, so no scale of "
                f"{ref.name!r} fits; raise max_current_a or check the friction model"
            )
        if _current_peak(model, ref, factor) > i_max:
            lo, hi = 0.0, factor
            # Invariant: lo fits, hi does not. The peak current grows with k (inertia and
            # viscous friction are linear in k, Coulomb friction is constant), so bisect.
            for _ in range(200):  # bounded: a pathological model must not hang the fit
                if hi - lo <= _BISECT_RTOL * hi:
                    break
                mid = 0.5 * (lo + hi)
                if _current_peak(model, ref, mid) <= i_max:
                    lo = mid
                else:
                    hi = mid
            if lo <= 0.0:
                raise LimitError(
                    f"reference {ref.name!r} exceeds the current limit {i_max:g} A at every "
                    f"scale down to {hi:.3g}; no scale fits: raise max_current_a or check the "
                    "current model"
                )
            factor, binding = lo, "current"

    return ScaleFit(
        factor=float(factor),
        binding_limit=binding,
        peaks=peaks(ref, envelope, factor),
        limits=limits,
    )


def check(ref: Reference, envelope: Envelope, factor: float) -> dict[str, float]:
    """Check ``factor * ref`` against every limit of ``envelope``.

    Parameters
    ----------
    ref : Reference
        The reference at amplitude 1.
    envelope : Envelope
        The table's limits.
    factor : float
        The amplitude factor to check.

    Returns
    -------
    dict of str to float
        The peaks of ``factor * ref``.

    Raises
    ------
    LimitError
        Naming the most exceeded limit, the peak, the limit and the fix.
    """
    require_positive("scale factor", factor)
    # The kinematic limits first: a factor far beyond them would overflow the current model
    # and blame it, where the user's --scale is the cause.
    kinematics = replace(envelope, current_model=None)
    pk = peaks(ref, kinematics, factor)
    worst = worst_violation(pk, kinematics)
    if worst is None:
        pk = peaks(ref, envelope, factor)
        worst = worst_violation(pk, envelope)
    if worst is not None:
        try:
            hint = f"at most {fit_scale(ref, envelope).factor:.4g}"
        except LimitError:
            hint = "none fits"
        raise LimitError(
            f"scale {factor:g} takes {ref.name!r} to {worst}; "
            f"use a smaller --scale ({hint}) or omit it to fit automatically"
        )
    return pk


def worst_violation(pk: dict[str, float], envelope: Envelope) -> str | None:
    """The most exceeded limit as "a peak velocity of 1.9 m/s, above the table's velocity
    limit 0.1 m/s" (the one a smaller amplitude must cure first), or None when all hold. A
    non-finite peak exceeds every limit."""
    limits = envelope.limits()
    over = {k: (pk[k] / limits[k] if math.isfinite(pk[k]) else math.inf)
            for k in LIMITS if k in limits and not pk[k] <= limits[k]}
    if not over:
        return None
    key = max(over, key=lambda k: over[k])
    what = "stroke (with margin)" if key == "stroke" else key
    return (f"a peak {key} of {pk[key]:.4g} {LIMITS[key]}, above the table's {what} limit "
            f"{limits[key]:.4g} {LIMITS[key]}")


def apply(ref: Reference, factor: float, *, time_scale: float = 1.0) -> Reference:
    """``ref`` with its amplitude multiplied by ``factor``.

    Parameters
    ----------
    ref : Reference
        The reference.
    factor : float
        The amplitude factor.
    time_scale : float
        Compress time by this factor first (:func:`compress_time`).

    Returns
    -------
    Reference
        The scaled reference; the factors are recorded in its metadata.
    """
    require_positive("scale factor", factor)
    base = compress_time(ref, time_scale) if time_scale != 1.0 else ref
    meta = dict(base.metadata)
    meta["scale_factor"] = float(meta.get("scale_factor", 1.0)) * factor
    return Reference(
        t_s=base.t_s,
        x_m=factor * base.x_m,
        v_m_s=factor * base.v_m_s,
        a_m_s2=factor * base.a_m_s2,
        dt_s=base.dt_s,
        name=base.name,
        metadata=meta,
    )


def compress_time(ref: Reference, time_scale: float) -> Reference:
    """``ref`` played ``time_scale`` times faster at unchanged displacement (similitude).

    Parameters
    ----------
    ref : Reference
        The reference.
    time_scale : float
        lambda: ``x'(t) = x(lambda t)``, ``v' = lambda v``, ``a' = lambda^2 a``.

    Returns
    -------
    Reference
        On the same time step, ``1 / lambda`` as long.
    """
    require_positive("time_scale", time_scale)
    require_range("time_scale", time_scale, 0.01, 100.0)
    if time_scale == 1.0:
        return ref
    from scipy.interpolate import CubicSpline  # a second's import, for compressed runs only

    n_out = math.floor(ref.duration_s / time_scale / ref.dt_s + 1e-9) + 1
    t_out = np.arange(n_out) * ref.dt_s
    tau = np.minimum(t_out * time_scale, ref.t_s[-1])
    # x, v, a are sampled separately (each exact at the samples); a spline through each keeps
    # them as consistent as the original series, far better than linear interpolation.
    x = CubicSpline(ref.t_s, ref.x_m)(tau)
    v = CubicSpline(ref.t_s, ref.v_m_s)(tau) * time_scale
    a = CubicSpline(ref.t_s, ref.a_m_s2)(tau) * time_scale**2
    meta = dict(ref.metadata)
    meta["time_scale"] = float(meta.get("time_scale", 1.0)) * time_scale
    return Reference(
        t_s=t_out, x_m=x, v_m_s=v, a_m_s2=a, dt_s=ref.dt_s, name=ref.name, metadata=meta
    )
