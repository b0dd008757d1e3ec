"""Figures of the lab workflow: the identified response and the iteration's convergence."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def frf_figure(ident: Any, path: Path,
               lab_band_hz: tuple[float, float] | None = None) -> Path:
    """Magnitude, phase and coherence of H_aa and H_xx; the usable band shaded blue, the lab's
    band (metrics/band.py) marked (outside it grey), each resonance and antiresonance labelled
    in the legend."""
    from shaketable.figures.palette import lab_band_label, mark_band, series_style
    from shaketable.metrics.band import DEFAULT_BAND_HZ

    plt = _pyplot()
    band = DEFAULT_BAND_HZ if lab_band_hz is None else lab_band_hz
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    lo, hi = ident.excitation.band_hz
    for i, (frf, label) in enumerate(((ident.frf_a, "acceleration (H_aa)"),
                                      (ident.frf_x, "displacement (H_xx)"))):
        sel = (frf.f_hz >= lo) & (frf.f_hz <= hi)  # outside the excitation H means nothing
        style = series_style(i)
        ax[0].semilogx(frf.f_hz[sel], frf.magnitude_db[sel], label=label, **style)
        ax[1].semilogx(frf.f_hz[sel], frf.phase_deg[sel], label=label, **style)
        ax[2].semilogx(frf.f_hz[sel], frf.coherence[sel], label=label, **style)
    if ident.usable_band_hz:
        for a in ax:
            a.axvspan(*ident.usable_band_hz, color="#56B4E9", alpha=0.12, lw=0, zorder=0,
                      label="usable band" if a is ax[0] else None)
    ax[0].set_xlim(lo, hi)
    for a in ax:
        mark_band(a, *band, lab_band_label(band))
    for f in ident.resonances_hz:
        ax[0].axvline(f, color="#D55E00", ls=":", lw=1.2, label=f"resonance {f:.2f} Hz")
    for f in ident.antiresonances_hz:
        ax[0].axvline(f, color="#56B4E9", ls="-.", lw=1.2, label=f"antiresonance {f:.2f} Hz")
    ax[2].axhline(ident.coherence_threshold, color="k", ls="--", lw=0.8,
                  label=f"coherence {ident.coherence_threshold:g}")
    ax[0].set_ylabel("|H| (dB)")
    ax[1].set_ylabel("phase (deg)")
    ax[2].set_ylabel("coherence")
    ax[2].set_xlabel("frequency (Hz)")
    ax[0].legend(loc="best", fontsize=7)
    ax[2].legend(loc="lower left", fontsize=7)
    run = ident.run
    ax[0].set_title(f"drive to achieved: {run.get('controller')} + {run.get('estimator')}"
                    f"{', structure' if run.get('structure') else ''}; "
                    f"{ident.excitation.name}; shaded: coherence >= "
                    f"{ident.coherence_threshold:g}", fontsize=9)
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def convergence_figure(history: list[dict[str, Any]], spectra: list[dict[str, Any]],
                       path: Path) -> Path:
    """NRMSE and spectrum share per pass (top); achieved over target PSa per pass (bottom)."""
    plt = _pyplot()
    fig, ax = plt.subplots(2, 1, figsize=(8, 8))
    k = np.arange(len(history))
    ax[0].plot(k, [h["nrmse_acceleration_pct"] for h in history], "o-",
               label="acceleration NRMSE (%)")
    ax2 = ax[0].twinx()
    ax2.plot(k, [h["psa_within_10pct"] for h in history], "s--", color="C1",
             label="PSa within +-10 % (%)")
    ax2.set_ylim(0, 105)
    ax[0].set_xticks(k, [f"L{h['level']:g}/{h['pass']}" for h in history], fontsize=8)
    ax[0].set_xlabel("level / pass")
    ax[0].set_ylabel("NRMSE (%)")
    ax2.set_ylabel("share of periods (%)")
    lines = ax[0].get_lines() + ax2.get_lines()
    ax[0].legend(lines, [ln.get_label() for ln in lines], loc="center right", fontsize=8)
    ax[0].grid(True, alpha=0.3)
    if spectra:
        # The spectra of the passes lie on top of each other at this scale; their ratio to the
        # target is what the +-10 % criterion reads.
        for h, sp in zip(history, spectra, strict=True):
            if h["level"] != history[-1]["level"] and h is not history[0]:
                continue
            ratio = np.asarray(sp["psa_achieved_m_s2"]) / np.asarray(sp["psa_reference_m_s2"])
            ax[1].semilogx(sp["periods_s"], ratio, lw=1,
                           label=f"level {h['level']:g}, pass {h['pass']}")
        ax[1].axhspan(0.9, 1.1, color="0.9", zorder=0, label="+-10 %")
        ax[1].axhline(1.0, color="k", lw=0.8)
        ax[1].set_xlabel("period (s)")
        ax[1].set_ylabel("PSa achieved / target (5 % damping)")
        ax[1].legend(fontsize=7, loc="best")
        ax[1].grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
