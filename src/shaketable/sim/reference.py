"""From a record name or path to the 1 kHz reference the table can play, with its scale."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from shaketable.params import require_positive
from shaketable.sim.config import TwinConfig


@dataclass(frozen=True)
class PreparedReference:
    """A processed, scaled reference and how it was scaled (:func:`prepare_reference`).

    Attributes
    ----------
    reference : Reference
        t, x, v, a at the control rate.
    motion : str
        The record's name.
    scale_factor : float
        The amplitude factor applied.
    binding_limit : str
        The envelope's limit that set the factor, or "user" for an explicit scale.
    fit : ScaleFit
        The envelope's fit: the peaks against each limit.
    """

    reference: Any  # shaketable.motions.processing.Reference
    motion: str
    scale_factor: float
    binding_limit: str  # the limit that set the factor, or "user" for an explicit --scale
    fit: Any  # the ScaleFit of the envelope (peaks and limits)

    @property
    def record_end_s(self) -> float | None:
        """The run time at which the record ends (its run-out at rest follows); None where
        the reference does not say (a drive file's): the run's end then."""
        return getattr(self.reference, "record_end_s", None)


def envelope_for(cfg: TwinConfig, structure: bool):
    """The table's envelope: stroke with margin, velocity, acceleration, the drive's current."""
    from shaketable.motions.scaling import Envelope

    table = cfg.table
    lim = cfg.limits
    return Envelope(
        stroke_m=lim.stroke_m,
        max_velocity_m_s=lim.max_velocity_m_s,
        max_acceleration_m_s2=lim.max_acceleration_m_s2,
        max_current_a=cfg.drive.current_limit_a,
        current_model=lambda a, v: table.required_current_a(a, v, structure),
    )


def prepare_reference(
    motion: str, cfg: TwinConfig, *, structure: bool = False, duration_s: float | None = None,
    scale: float | None = None, rate_hz: float = 1000.0, time_scale: float = 1.0,
    start_s: float = 0.0,
) -> PreparedReference:
    """Load, process and scale ``motion``; an explicit ``scale`` is checked, never silently cut.

    Parameters
    ----------
    motion : str
        A built-in record's name (``shaketable motions list``) or a file's path (.AT2, .csv,
        .txt).
    cfg : TwinConfig
        The configuration whose limits and drive give the envelope.
    structure : bool
        The test structure is mounted (its mass counts in the acceleration limit).
    duration_s : float, optional
        Crop the record to this many seconds.
    scale : float, optional
        Amplitude factor; None: the largest that fits the envelope.
    rate_hz : float
        The reference's sample rate.
    time_scale : float
        Above 1, play the record that many times faster before fitting (similitude for a
        reduced-scale specimen: velocity x lambda, acceleration x lambda^2 at equal
        displacement).
    start_s : float
        Start the crop this many seconds into the record.

    Returns
    -------
    PreparedReference
        The reference (x, v, a at ``rate_hz``), the record's name, the factor, the limit that
        set it ("user" for an explicit ``scale``) and the envelope's fit.

    Raises
    ------
    MotionError
        The record cannot be found or read.
    ConfigError
        A duration or scale that is not positive.
    LimitError
        No scale fits the envelope, or an explicit ``scale`` takes the reference outside it.
    """
    from shaketable.motions import scaling
    from shaketable.motions.library import load
    from shaketable.motions.processing import process

    if duration_s is not None:
        require_positive("--duration", duration_s)
    if scale is not None:
        require_positive("--scale", scale)
    gm = load(motion)
    ref = process(gm, rate_hz, start_s=start_s, duration_s=duration_s)
    if time_scale != 1.0:
        ref = scaling.compress_time(ref, time_scale)
    env = envelope_for(cfg, structure)
    fit = scaling.fit_scale(ref, env)
    if scale is None:
        factor, binding = fit.factor, fit.binding_limit
    else:
        scaling.check(ref, env, scale)
        factor, binding = scale, "user"
    return PreparedReference(scaling.apply(ref, factor), gm.name, float(factor), binding, fit)


def check_drive(drive: Any, name: str, cfg: TwinConfig, structure: bool) -> None:
    """A drive file (``shaketable iterate``) is played as it is, so it must keep every limit of
    the table's envelope, as an explicit ``--scale`` must; else :class:`LimitError` naming the
    drive and the most exceeded limit."""
    import numpy as np

    from shaketable.errors import LimitError
    from shaketable.motions import scaling
    from shaketable.motions.processing import Reference

    n = drive.x_m.size
    ref = Reference(np.arange(n) * drive.dt_s, drive.x_m, drive.v_m_s, drive.a_m_s2,
                    drive.dt_s, name)
    env = envelope_for(cfg, structure)
    worst = scaling.worst_violation(scaling.peaks(ref, env), env)
    if worst is not None:
        raise LimitError(
            f"--drive {name}: the drive reaches {worst}; regenerate it with shaketable iterate "
            "at a smaller --scale, or play its record with --motion")


def check_crop(prepared: PreparedReference, start: float, duration: float | None) -> None:
    """The crop asked for (``--start``, ``--duration``) lies inside the record, else
    :class:`ConfigError`: a crop cut short by the record's end would be scaled to the envelope
    from what little is left (0.05 s of Kobe scaled 6.6e6)."""
    from shaketable.errors import ConfigError

    meta = prepared.reference.metadata
    if duration is None or meta.get("duration_s") is None:
        return
    kept, dt = meta["duration_s"], meta["record_dt_s"]
    if kept < duration - 2 * dt:
        raise ConfigError(
            f"--start {start:g} --duration {duration:g}: the record {meta['record']!r} ends "
            f"{kept:.3f} s after the start; give an earlier --start or a --duration of at "
            f"most {kept:.3f}")
