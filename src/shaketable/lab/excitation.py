"""Identification signals: band-limited white or pink noise, or a logarithmic chirp.

Each is an acceleration with a chosen RMS inside a band, turned into a consistent reference
triple by lab.spectral (x, v, a exact derivatives of each other), with quiet lead-in/out and
smooth ramps so the table starts and ends at rest. Noise is built in the frequency domain:
unit magnitude (white, flat acceleration PSD) or 1/sqrt(f) (pink, PSD ~ 1/f), uniformly random
phase from the seed, raised-cosine band edges of 10 % of each edge frequency so the record has
no sharp spectral edge ringing over its length. A chirp sweeps the band with a logarithmic
frequency law (equal time per octave) at constant acceleration amplitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shaketable.errors import ConfigError
from shaketable.lab.spectral import triple_from_spectrum
from shaketable.memory import require_memory
from shaketable.params import require_positive

SIGNALS = ("white", "pink", "chirp")


@dataclass(frozen=True)
class Excitation:
    """A reference triple at 1 kHz with its description (duck-types motions' Reference)."""

    t_s: np.ndarray
    x_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray
    dt_s: float
    kind: str
    band_hz: tuple[float, float]
    rms_m_s2: float
    steady: slice  # the samples between the ramps, used for the estimate

    @property
    def name(self) -> str:
        lo, hi = self.band_hz
        return f"{self.kind} {lo:g}-{hi:g} Hz, {self.rms_m_s2:g} m/s^2 RMS"


def _band_weight(f: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """1 inside [lo, hi], raised-cosine roll-off over 10 % of each edge, 0 beyond."""
    w = np.zeros_like(f)
    w[(f >= lo) & (f <= hi)] = 1.0
    for edge, sign in ((lo, -1.0), (hi, 1.0)):
        width = 0.1 * edge
        d = sign * (f - edge)
        sel = (d > 0) & (d < width)
        w[sel] = 0.5 * (1.0 + np.cos(math.pi * d[sel] / width))
    return w


def check_band(band_hz: tuple[float, float], dt_s: float) -> None:
    lo, hi = band_hz
    nyq = 0.5 / dt_s
    if not (0 < lo < hi <= 0.4 / dt_s):
        raise ConfigError(f"--band {lo:g},{hi:g}: expected 0 < low < high <= {0.8 * nyq:g} Hz "
                          "(80 % of the control rate's Nyquist frequency); give e.g. 0.5,50")


def make_excitation(kind: str = "white", *, band_hz: tuple[float, float] = (0.5, 50.0),
                    rms_m_s2: float = 0.5, duration_s: float = 60.0, seed: int = 0,
                    dt_s: float = 1e-3, ramp_s: float = 1.0, quiet_s: float = 0.5
                    ) -> Excitation:
    """The identification reference: ``kind`` in SIGNALS, acceleration RMS over the steady part."""
    if kind not in SIGNALS:
        raise ConfigError(f"--signal {kind!r} is unknown; expected one of {', '.join(SIGNALS)}")
    require_positive("--rms", rms_m_s2)
    require_positive("--duration", duration_s)
    check_band(band_hz, dt_s)
    lo, hi = band_hz
    if duration_s < 4.0 / lo + 2 * ramp_s:
        raise ConfigError(f"--duration {duration_s:g}: expected at least {4.0 / lo + 2 * ramp_s:g}"
                          f" s for a band starting at {lo:g} Hz (four periods plus the ramps);"
                          " give a longer duration or a higher low edge")
    # the peak, measured with tracemalloc for each kind at 60 s: about 30 arrays of the steps
    require_memory(8 * 30 * (duration_s / dt_s), f"--duration {duration_s:g} of excitation "
                   f"at {1 / dt_s:g} Hz", "expected minutes of excitation (the default is 60 s)")
    n_core = round(duration_s / dt_s)
    n_q = round(quiet_s / dt_s)
    n = n_core + 2 * n_q
    if kind == "chirp":
        t = np.arange(n_core) * dt_s
        k = math.log(hi / lo) / duration_s
        phase = 2 * math.pi * lo * (np.exp(k * t) - 1.0) / k
        a_core = np.sin(phase)
        spec = np.fft.rfft(a_core, 2 * n_core)
        spec *= _band_weight(np.fft.rfftfreq(2 * n_core, dt_s), 0.7 * lo, 1.3 * hi) > 0
    else:
        rng = np.random.default_rng(seed)
        f = np.fft.rfftfreq(n_core, dt_s)
        mag = _band_weight(f, lo, hi)
        if kind == "pink":
            mag = mag / np.sqrt(np.where(f > 0, f, np.inf))
        spec = mag * np.exp(2j * math.pi * rng.random(f.size))
        # A spectrum on n_core points is periodic: take its time series, then integrate with
        # the usual zero-padding (the ramps make the ends quiet anyway).
        a_core = np.fft.irfft(spec, n_core)
        spec = np.fft.rfft(a_core, 2 * n_core)
    x, v, a = triple_from_spectrum(spec, 2 * n_core, n_core, dt_s, 0.5 * lo, ramp_s)
    n_ramp = round(ramp_s / dt_s)
    steady_core = slice(n_ramp, n_core - n_ramp)
    gain = rms_m_s2 / float(np.sqrt(np.mean(a[steady_core] ** 2)))
    pad = np.zeros(n_q)
    x, v, a = (np.concatenate([pad, gain * s, pad]) for s in (x, v, a))
    return Excitation(np.arange(n) * dt_s, x, v, a, dt_s, kind, (float(lo), float(hi)),
                      float(rms_m_s2), slice(n_q + n_ramp, n_q + n_core - n_ramp))


def check_envelope(exc: Excitation, cfg, structure: bool) -> None:
    """Refuse an excitation the table cannot play (stroke, velocity, acceleration, current)."""
    from shaketable.motions import scaling
    from shaketable.motions.processing import Reference
    from shaketable.sim.reference import envelope_for

    ref = Reference(exc.t_s, exc.x_m, exc.v_m_s, exc.a_m_s2, exc.dt_s, exc.name)
    env = envelope_for(cfg, structure)
    fit = scaling.fit_scale(ref, env)
    if fit.factor < 1.0:
        raise ConfigError(
            f"--rms {exc.rms_m_s2:g} m/s^2 in {exc.band_hz[0]:g}-{exc.band_hz[1]:g} Hz exceeds "
            f"the table's {fit.binding_limit} limit (fits up to {fit.factor * exc.rms_m_s2:.3g}"
            " m/s^2 RMS); lower --rms or raise the band's low edge")
