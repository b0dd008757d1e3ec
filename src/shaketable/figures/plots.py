"""Plots people look at: reference against achieved motion (like the paper's Figures 3-6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from shaketable.figures.palette import (
    REFERENCE,
    lab_band_label,
    mark_band,
    series_style,
)
from shaketable.metrics.band import DEFAULT_BAND_HZ, MIN_SAMPLES, bandpass
from shaketable.sim.result import RunResult

_PANELS = (
    ("x_ref_m", "x_m", "displacement (mm)", 1e3),
    ("v_ref_m_s", "v_m_s", "velocity (mm/s)", 1e3),
    ("a_ref_m_s2", "a_m_s2", "acceleration (m/s²)", 1.0),
)


def _zoom_window(t: np.ndarray, ref: np.ndarray, width_s: float = 4.0) -> tuple[float, float]:
    """A window of ``width_s`` around the reference's strongest motion."""
    if t.size == 0:
        return 0.0, width_s
    i = int(np.argmax(np.abs(ref)))
    lo = max(float(t[0]), float(t[i]) - width_s / 2)
    return lo, min(float(t[-1]), lo + width_s)


# The full-record panels of a longer run show each signal's envelope: the min and max of each of
# ENVELOPE_BINS runs of samples (10,000 points, ten per pixel of the panel), not every sample.
ENVELOPE_ABOVE = 200_000  # samples (200 s); shorter runs are drawn sample by sample
ENVELOPE_BINS = 5000


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS
             ) -> tuple[np.ndarray, np.ndarray]:
    """The samples of ``y`` that a line of the whole record shows: per bin of equal length its
    smallest and its largest, in time order (NaN for a bin without a finite sample)."""
    n = y.size
    width = -(-n // bins)  # samples per bin
    nb = -(-n // width)
    pad = nb * width - n
    finite = np.isfinite(y)
    lo = np.where(finite, y, np.inf)
    hi = np.where(finite, y, -np.inf)
    if pad:
        lo = np.concatenate([lo, np.full(pad, np.inf)])
        hi = np.concatenate([hi, np.full(pad, -np.inf)])
    base = np.arange(nb) * width
    i_lo = base + np.argmin(lo.reshape(nb, width), axis=1)
    i_hi = base + np.argmax(hi.reshape(nb, width), axis=1)
    del lo, hi
    idx = np.sort(np.stack([i_lo, i_hi], axis=1), axis=1).ravel()
    idx = np.minimum(idx, n - 1)
    ye = y[idx].astype(float)
    ye[~finite[idx]] = np.nan
    return t[idx], ye


def tracking_figure(result: RunResult, path: Path, title: str | None = None,
                    band_hz: tuple[float, float] = DEFAULT_BAND_HZ) -> Path:
    """Reference against achieved displacement, velocity and acceleration, full and zoomed;
    the achieved acceleration also band-passed to the lab's band ``band_hz`` (metrics/band.py),
    the signal the lab judges, since the raw one carries the drivetrain's rattle.

    Each signal is asked for once (a streamed run reads it from its file); a run longer than
    ENVELOPE_ABOVE samples shows its envelope in the full-record panels. The reference is
    drawn last, on top.
    """
    # A rig run's folder holds every armed step; a step whose sample never came has no time
    # (NaN), which would make the axis limits NaN: such steps are left out.
    t_all = np.asarray(result["t_s"])
    ok = np.isfinite(t_all)
    every = bool(ok.all())
    t = t_all if every else t_all[ok]

    def pick(name: str) -> np.ndarray:
        v = np.asarray(result[name])
        return v if every else v[ok]

    lo, hi = _zoom_window(t, pick("a_ref_m_s2"))
    # t is increasing: the zoom is the slice of the samples in [lo, hi].
    zoom = slice(int(np.searchsorted(t, lo, "left")), int(np.searchsorted(t, hi, "right")))
    isolated = {name: _intervals(pick(name), t) for name in _ISOLATION
                if name in result.signals}
    long_run = t.size > ENVELOPE_ABOVE
    fig, axes = plt.subplots(3, 2, figsize=(13, 8.5), sharex="col",
                             gridspec_kw={"width_ratios": [2.2, 1]})
    achieved, judged = series_style(1), series_style(0)
    for row, (ref_name, ach_name, label, scale) in enumerate(_PANELS):
        ref, ach = pick(ref_name), pick(ach_name)
        banded = _banded(ach, t, band_hz) if ach_name == "a_m_s2" else None
        for col in (0, 1):
            if col == 1:
                tt, r, a = t[zoom], ref[zoom], ach[zoom]
                b = None if banded is None else banded[zoom]
            elif long_run:
                (tt, r), (_, a) = envelope(t, ref), envelope(t, ach)
                b = None if banded is None else envelope(t, banded)[1]
            else:
                tt, r, a, b = t, ref, ach, banded
            ax = axes[row, col]
            # thick under the thin reference, so both show where they agree; thin for the
            # acceleration, whose rattle would otherwise cover the panel
            ax.plot(tt, a * scale, color=achieved["color"], alpha=0.6, zorder=2,
                    lw=0.7 if banded is not None else 2.2, label="achieved")
            if b is not None:
                ax.plot(tt, b * scale, lw=1.0, zorder=3, **judged,
                        label=f"achieved in the {lab_band_label(band_hz)}")
            ax.plot(tt, r * scale, **{**REFERENCE, "lw": 0.9})
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
            _shade_faults(ax, result, t, isolated, first=(row == 0 and col == 0))
            if t.size:
                ax.set_xlim(*((t[0], t[-1]) if col == 0 else (lo, hi)))
        del ref, ach, banded
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[2, 0].legend(loc="upper right", fontsize=8)
    axes[0, 1].set_title(f"zoom {lo:.1f}-{hi:.1f} s", fontsize=9)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    m = result.meta
    fig.suptitle(title or (f"{m.get('motion', '?')}: {m.get('controller', '?')} + "
                           f"{m.get('estimator', '?')}"
                           f"{' with structure' if m.get('structure') else ''}"
                           f"{'  [PARTIAL]' if m.get('partial') else ''}"))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _banded(a: np.ndarray, t: np.ndarray, band_hz: tuple[float, float]) -> np.ndarray | None:
    """``a`` band-passed to the lab's band as metrics/band.py judges it (None when too short
    or when the record has gaps)."""
    if a.size < MIN_SAMPLES or not np.all(np.isfinite(a)):
        return None
    return bandpass(a, float(np.median(np.diff(t))), band_hz)


_ISOLATION = ("isolated_encoder", "isolated_camera", "isolated_accel", "isolated_shaft")


def _intervals(flag: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    f = np.r_[False, flag > 0.5, False]
    edges = np.flatnonzero(np.diff(f.astype(int)))
    return [(t[a], t[min(b, t.size - 1)]) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _shade_faults(ax, result: RunResult, t: np.ndarray,
                  isolated: dict[str, list[tuple[float, float]]], first: bool) -> None:
    """Injected faults in orange, the filters' isolation of a channel in blue."""
    if t.size == 0:
        return
    for i, f in enumerate(result.meta.get("faults") or []):
        end = t[-1] if f["duration_s"] is None else f["start_s"] + f["duration_s"]
        ax.axvspan(f["start_s"], end, color="tab:orange", alpha=0.15,
                   label="fault" if first and i == 0 else None)
    n = 0
    for intervals in isolated.values():
        for a, b in intervals:
            ax.axvspan(a, b, color="tab:blue", alpha=0.12,
                       label="channel isolated" if first and n == 0 else None)
            n += 1


def comparison_figure(signals: dict[str, dict[str, np.ndarray]], path: Path, title: str,
                      zoom_s: tuple[float, float] | None = None) -> Path:
    """Reference against several configurations' achieved motion (the paper's Figures 3-6)."""
    names = list(signals)
    # The reference from the longest run: a run stopped by a limit switch ends early, and each
    # configuration is drawn on its own time base.
    first = max(signals.values(), key=lambda sig: np.size(sig["t_s"]))
    t = np.asarray(first["t_s"], dtype=float)
    lo, hi = zoom_s or _zoom_window(t, np.asarray(first["a_ref_m_s2"], dtype=float), 3.0)
    fig, axes = plt.subplots(3, 2, figsize=(13, 8.5), sharex="col",
                             gridspec_kw={"width_ratios": [2.2, 1]})
    for row, (ref_name, ach_name, label, scale) in enumerate(_PANELS):
        for col, zoomed in enumerate((False, True)):
            ax = axes[row, col]
            for i, name in enumerate(names):
                ts = np.asarray(signals[name]["t_s"], dtype=float)
                sel = (ts >= lo) & (ts <= hi) if zoomed else slice(None)
                stopped = ts.size < t.size and ts.size > 0
                ax.plot(ts[sel], np.asarray(signals[name][ach_name])[sel] * scale,
                        lw=0.9, alpha=0.85, zorder=2,
                        label=f"{name} (stopped at {ts[-1]:.1f} s)" if stopped else name,
                        **series_style(i))
            sel = (t >= lo) & (t <= hi) if zoomed else slice(None)
            ax.plot(t[sel], np.asarray(first[ref_name])[sel] * scale, **REFERENCE)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 1].set_title(f"zoom {lo:.1f}-{hi:.1f} s", fontsize=9)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def spectra_figure(spectra: dict[str, dict[str, list[float]]], path: Path, title: str,
                   band_hz: tuple[float, float] = DEFAULT_BAND_HZ) -> Path:
    """5 %-damped PSa of the reference and of each configuration's achieved acceleration; the
    periods of the lab's band ``band_hz`` marked."""
    fig, ax = plt.subplots(figsize=(8.5, 5.2))
    first = next(iter(spectra.values()))
    periods = np.asarray(first["periods_s"])
    ref = np.asarray(first["psa_reference_m_s2"])
    ax.fill_between(periods, 0.9 * ref, 1.1 * ref, color="0.85", zorder=1,
                    label="reference ±10 %")
    for i, (name, sp) in enumerate(spectra.items()):
        ax.plot(periods, sp["psa_achieved_m_s2"], lw=1.1, zorder=2, label=name,
                **series_style(i))
    ax.plot(periods, ref, **{**REFERENCE, "lw": 1.6})
    ax.set_xscale("log")
    mark_band(ax, 1.0 / band_hz[1], 1.0 / band_hz[0],
              f"periods of the {lab_band_label(band_hz)}")
    ax.set_xlabel("period (s)")
    ax.set_ylabel("PSa, 5 % damping (m/s²)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def timing_figure(timing: dict, lateness_ns: np.ndarray, compute_ns: np.ndarray,
                  path: Path) -> None:
    """A real-time run's cycles: wake lateness and compute time against the 1 ms period.

    Parameters
    ----------
    timing : dict
        The run's timing summary (``cycles``, ``missed_deadlines``, ``mode``,
        ``p50_lateness_us``: None when the loop did not sleep on the wall clock).
    lateness_ns, compute_ns : ndarray
        Each cycle's wake lateness and compute time, ns.
    path : Path
        The PNG to write.
    """
    t = timing
    fig, ax = plt.subplots(1, 1, figsize=(7, 3.2))
    ax.set_title(f"loop timing: {t['cycles']} cycles, {t['missed_deadlines']} missed deadlines"
                 f" ({t['mode']})", fontsize=9)
    if t["p50_lateness_us"] is not None:
        ax.semilogy(lateness_ns / 1e3 + 0.01, ".", ms=1, label="wake lateness (us)")
    ax.semilogy(compute_ns / 1e3 + 0.01, ".", ms=1, label="compute (us)")
    ax.axhline(1000, color="r", lw=0.8, label="1 ms period")
    ax.set_xlabel("cycle")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
