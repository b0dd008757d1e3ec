"""Offline transfer-function iteration (TFI) of the drive, with a level schedule.

The drive is a consistent reference triple (lab.spectral); the iteration works on its
acceleration spectrum. For a consistent triple drive-to-achieved displacement and acceleration
are the same transfer function (A = -w^2 X on both sides, so H_aa = H_xx, which identify
measures: the two agree to the estimate's error), so iterating on acceleration and deriving x, v
is the same linear update as iterating on displacement with H_xx; acceleration is chosen
because the targets (NRMSE of acceleration, the response spectrum, PGA) are acceleration
measures and it weights the error where they look, not at the lowest frequencies.

    G(f)        = W(f) conj(H) / (|H|^2 + eps max|H|^2)   regularised inverse (Tikhonov)
    drive_0     = target + (G - W) target          (H^-1 in the band, the target outside)
    drive_k+1   = drive_k + gain G (target - achieved_k)

W(f) is 1 inside the band where the coherence is at least the threshold, with raised-cosine
edges, and 0 elsewhere: outside the identified band the correction is zero, so the drive there
is the target itself (at low frequency the position loop's integral makes H -> 1, and above the
band nothing is known). Each correction is brought to rest at the ends (0.5 s ramps inside the
record's quiet lead-in and lead-out) so the drive starts and ends at rest.

Levels (e.g. 0.25, 0.5, 1.0): each level's target is the level times the full target. Its first
drive carries the previous level's best correction over: ``carry = "add"`` (default) adds the
correction (best drive - previous target) unscaled to the new target, ``"scale"`` scales the
whole drive by the ratio of levels (textbook TFI: exact for a linear table). On this twin the
residual after the first pass is mostly level-independent (Coulomb friction at reversals,
encoder quantisation), so "add" starts each level closer (docs/workflow.md has the numbers);
either way assumes the table behaves alike between levels -- the known weak point of TFI
(docs/workflow.md). Each pass runs on
a new noise realisation (seed + pass number), as a real table would. A level stops when the
spectrum criterion is met (share of periods within +-10 % >= spectrum_target_pct) or when
neither the acceleration NRMSE (by min_improvement, relative) nor the spectrum share improve;
the best pass's drive (largest spectrum share, then lowest NRMSE) goes on to the next level.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shaketable.errors import ConfigError
from shaketable.lab.drive_file import Triple, write_drive
from shaketable.lab.frf import FRF
from shaketable.lab.player import PlaybackStoppedError, TwinPlayer
from shaketable.lab.spectral import triple_from_spectrum

RAMP_S = 0.5


MIN_LEVEL = 0.01  # the smallest level, as a factor of the target


@dataclass(frozen=True)
class IterationSettings:
    levels: tuple[float, ...] = (1.0,)
    iterations: int = 3  # corrections after each level's first pass
    gain: float = 0.8
    eps: float = 0.01  # regularisation, relative to max |H|^2 in the band
    coherence_threshold: float = 0.8
    band_hz: tuple[float, float] | None = None  # None: the usable band of the FRF
    spectrum_target_pct: float = 95.0
    min_improvement: float = 0.02
    stop_early: bool = True  # False: run every iteration at every level
    carry: str = "add"  # next level's first drive: the best drive's correction (drive -
    #                     target) "add"ed unscaled to the new target, or the drive "scale"d

    def __post_init__(self) -> None:
        # Below 1 % of the target a level is the table's noise floor, not a test of it: its
        # NRMSE and PGA ratio would judge the sensors' noise.
        if not self.levels or any(not MIN_LEVEL <= lv <= 1.0 for lv in self.levels) or list(
                self.levels) != sorted(self.levels):
            raise ConfigError(f"--levels {','.join(f'{v:g}' for v in self.levels)}: expected "
                              f"rising factors in [{MIN_LEVEL:g}, 1]; give e.g. 0.25,0.5,1.0")
        if not 0 <= self.iterations <= 50:
            raise ConfigError(f"--iterations {self.iterations}: expected 0-50; give e.g. 3")
        if not 0 < self.gain <= 1.5:
            raise ConfigError(f"--gain {self.gain:g}: expected a value in (0, 1.5]; give 0.5-1")
        if not 0 < self.eps < 1:
            raise ConfigError(f"--eps {self.eps:g}: expected a value in (0, 1); give 0.01")
        if not 0 < self.spectrum_target_pct <= 100:
            raise ConfigError(f"--spectrum-target {self.spectrum_target_pct:g}: expected a share "
                              "of periods in (0, 100] %; give e.g. 95")
        if self.carry not in ("scale", "add"):
            raise ConfigError(f"--carry {self.carry!r}: expected scale or add")
        if not 0 < self.coherence_threshold < 1:
            raise ConfigError(f"--coherence {self.coherence_threshold:g}: expected a value in "
                              "(0, 1); give 0.9")


@dataclass
class IterationOutcome:
    history: list[dict[str, Any]] = field(default_factory=list)
    spectra: list[dict[str, Any]] = field(default_factory=list)
    best_drive: Triple | None = None
    best_pass: int = -1
    band_hz: tuple[float, float] | None = None
    baseline: dict[str, Any] | None = None
    levels_completed: list[float] = field(default_factory=list)
    stopped: str | None = None  # why the iteration ended before its last level, or None
    stop: Any = None  # the PlaybackStoppedError that ended it, if a run did


def band_weight(frf: FRF, f: np.ndarray, band_hz: tuple[float, float], threshold: float
                ) -> np.ndarray:
    """W(f): 1 in the band where coherence >= threshold, raised-cosine edges, 0 outside."""
    from shaketable.lab.excitation import _band_weight

    lo, hi = band_hz
    # the raised-cosine edges lie inside the band so that W = 0 wherever H was not measured
    w = _band_weight(f, lo / 0.9, hi / 1.1)
    return w * (frf.coherence_at(f) >= threshold)


def inverse_filter(frf: FRF, f: np.ndarray, band_hz: tuple[float, float], threshold: float,
                   eps: float) -> np.ndarray:
    """G(f) = W conj(H) / (|H|^2 + eps max|H|^2) on the grid f."""
    h = frf.at(f)
    w = band_weight(frf, f, band_hz, threshold)
    in_band = w > 0
    if not np.any(in_band):
        raise ConfigError(f"band {band_hz[0]:g}-{band_hz[1]:g} Hz: no frequency with coherence "
                          f">= {threshold:g}; identify at a higher level or lower --coherence")
    h2max = float(np.max(np.abs(h[in_band]) ** 2))
    return w * np.conj(h) / (np.abs(h) ** 2 + eps * h2max)


def correction(spec_a: np.ndarray, n_fft: int, n: int, dt_s: float, f_min: float) -> Triple:
    return Triple(*triple_from_spectrum(spec_a, n_fft, n, dt_s, f_min, RAMP_S), dt_s=dt_s)


def pass_metrics(achieved_a: np.ndarray, target_a: np.ndarray, dt_s: float
                 ) -> tuple[dict[str, Any], dict[str, Any]]:
    from shaketable.metrics.spectra import pga_ratio, spectrum_match
    from shaketable.metrics.tracking import nrmse_pct, rmse

    spec = spectrum_match(achieved_a, target_a, dt_s)
    return ({"nrmse_acceleration_pct": nrmse_pct(achieved_a, target_a),
             "rmse_acceleration_m_s2": rmse(achieved_a, target_a),
             "psa_within_10pct": spec["share_within_band_pct"],
             "pga_ratio": pga_ratio(achieved_a, target_a)}, spec)


def iterate_drive(target: Triple, frf: FRF, cfg: Any, settings: IterationSettings, *,
                  run_kw: dict[str, Any] | None = None, seed: int = 0,
                  out_dir: Path | None = None, drive_attrs: dict[str, Any] | None = None,
                  on_pass: Callable[[dict[str, Any]], None] | None = None,
                  baseline: bool = True, player: Any = None,
                  before_level: Callable[[float], bool] | None = None) -> IterationOutcome:
    """Iterate the drive for ``target``; save drive/achieved files in ``out_dir``.

    ``player`` plays each run (lab.player; default the twin with ``run_kw``). A run that
    stops (:class:`~shaketable.lab.player.PlaybackStoppedError`), or ``before_level(level)``
    answering False, ends the iteration: the outcome holds the passes completed and says why
    in ``stopped``."""
    from shaketable.lab.frf import usable_band

    run_kw = dict(run_kw or {})
    if player is None:
        player = TwinPlayer(cfg, **run_kw)
    dt, n = target.dt_s, target.n
    n_fft = 2 * n
    f = np.fft.rfftfreq(n_fft, dt)
    # The band is where H was measured (the excitation's band, or the coherent part of the
    # response when that is unknown), narrowed by the user's; inside it W keeps only the
    # frequencies whose coherence passes the threshold (a dip at a specimen's resonance drops
    # out without cutting the band in two).
    band = frf.excited_hz or usable_band(frf, settings.coherence_threshold)
    if settings.band_hz is not None:
        lo, hi = settings.band_hz
        band = (lo, hi) if band is None else (max(lo, band[0]), min(hi, band[1]))
    if band is None or band[0] >= band[1]:
        raise ConfigError("the identified response has no band with coherence >= "
                          f"{settings.coherence_threshold:g}; identify again at a higher --rms")
    G = inverse_filter(frf, f, band, settings.coherence_threshold, settings.eps)
    f_min = 0.8 * band[0]
    out = IterationOutcome(band_hz=band)
    pass_no = 0

    def run(drive: Triple, tgt: Triple, level: float, it: int) -> np.ndarray:
        nonlocal pass_no
        result = player.play(drive, seed + pass_no)
        if result.meta.get("interrupted"):
            raise PlaybackStoppedError(f"level {level:g}, pass {it}: interrupted (SIGINT or "
                                       "SIGTERM)", 130)
        if result.steps < n:
            raise ConfigError(f"level {level:g}, pass {it}: the run stopped "
                              f"({result.meta.get('safety_stop')}); lower --levels or check the"
                              " drive")
        achieved = np.asarray(result["a_m_s2"], dtype=float)
        metrics, spec = pass_metrics(achieved, tgt.a_m_s2, dt)
        entry = {"level": level, "pass": it, "seed": seed + pass_no, **metrics}
        if out_dir is not None:
            path = write_drive(out_dir / f"drive_L{level:g}_{it}.h5", drive, tgt,
                               level=level, iteration=it,
                               **{**(drive_attrs or {}), **player.where})
            entry["drive"] = str(path)
            _write_achieved(out_dir / f"achieved_L{level:g}_{it}.h5", result)
        out.history.append(entry)
        out.spectra.append(spec)
        pass_no += 1
        if on_pass is not None:
            on_pass(entry)
        return achieved

    try:
        _levels(out, target, frf, f, n_fft, band, G, f_min, settings, run, player, seed,
                baseline, before_level)
    except PlaybackStoppedError as stop:
        out.stopped, out.stop = str(stop), stop
    except KeyboardInterrupt:  # SIGINT, or SIGTERM (cli.main): between runs
        out.stop = PlaybackStoppedError("interrupted (SIGINT or SIGTERM) between runs", 130)
        out.stopped = str(out.stop)
    return out


def _levels(out: IterationOutcome, target: Triple, frf: FRF, f: np.ndarray, n_fft: int,
            band: tuple[float, float], G: np.ndarray, f_min: float,
            settings: IterationSettings, run: Callable[..., np.ndarray], player: Any,
            seed: int, baseline: bool, before_level: Callable[[float], bool] | None) -> None:
    dt, n = target.dt_s, target.n
    if baseline:
        # The target played as it is: what the table does without iteration (for reference).
        res = player.play(target.scaled(settings.levels[-1]), seed)
        if res.steps == n:
            out.baseline = pass_metrics(np.asarray(res["a_m_s2"]),
                                        settings.levels[-1] * target.a_m_s2, dt)[0]
    prev_level = None
    best: Triple | None = None
    for level in settings.levels:
        if before_level is not None and not before_level(level):
            out.stopped = f"level {level:g} not played: the operator declined it"
            return
        tgt = target.scaled(level)
        spec_t = np.fft.rfft(tgt.a_m_s2, n_fft)
        if best is None:
            # H^-1 in band (regularised), identity outside: target + W (H^-1 - 1) target.
            w = band_weight(frf, f, band, settings.coherence_threshold)
            drive = tgt + correction((G - w) * spec_t, n_fft, n, dt, f_min)
        elif settings.carry == "add":
            drive = tgt + (best + target.scaled(-prev_level))
        else:
            drive = best.scaled(level / prev_level)
        # Best pass: the largest share of the spectrum within +-10 % first (what the test is
        # judged by; on the realistic twin the NRMSE is dominated by a high-frequency rattle
        # that changes from pass to pass), then the lowest NRMSE.
        best_key = (math.inf, math.inf)
        last = (math.inf, -math.inf)
        for it in range(settings.iterations + 1):
            achieved = run(drive, tgt, level, it)
            entry = out.history[-1]
            nr = entry["nrmse_acceleration_pct"]
            share = entry["psa_within_10pct"]
            if (-share, nr) < best_key:
                best_key, best, out.best_pass = (-share, nr), drive, len(out.history) - 1
                out.best_drive = best
            met = entry["psa_within_10pct"] >= settings.spectrum_target_pct
            # "stops improving": neither the NRMSE (by min_improvement) nor the spectrum share
            stalled = (it > 0 and nr > last[0] * (1.0 - settings.min_improvement)
                       and share <= last[1])
            last = (nr, share)
            early = settings.stop_early and it > 0 and (met or stalled)
            if it == settings.iterations or early:
                break
            err = np.fft.rfft(tgt.a_m_s2 - achieved, n_fft)
            drive = drive + correction(settings.gain * G * err, n_fft, n, dt, f_min)
        prev_level = level
        out.levels_completed.append(level)


def _write_achieved(path: Path, result: Any) -> None:
    import h5py

    signals = getattr(result, "signals", result)
    with h5py.File(path, "w") as h5:
        for key in ("t_s", "x_ref_m", "v_ref_m_s", "a_ref_m_s2", "x_m", "v_m_s", "a_m_s2",
                    "torque_cmd_n_m", "iq_a"):
            if key in signals:
                h5.create_dataset(key, data=signals[key], compression="gzip",
                                  compression_opts=4)
        h5.attrs["note"] = "x_ref/v_ref/a_ref are the drive played; the target is in the drive file"
