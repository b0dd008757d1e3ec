"""Plots people look at: reference against achieved motion (like the paper's Figures 3-6)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from shaketable.experiment.result import RunResult  # noqa: E402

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


def tracking_figure(result: RunResult, path: Path, title: str | None = None) -> Path:
    """Reference against achieved displacement, velocity and acceleration, full and zoomed."""
    t = result["t_s"]
    fig, axes = plt.subplots(3, 2, figsize=(13, 8.5), sharex="col",
                             gridspec_kw={"width_ratios": [2.2, 1]})
    lo, hi = _zoom_window(t, result["a_ref_m_s2"])
    zoom = (t >= lo) & (t <= hi)
    for row, (ref_name, ach_name, label, scale) in enumerate(_PANELS):
        for col, sel in enumerate((slice(None), zoom)):
            ax = axes[row, col]
            ax.plot(t[sel], result[ref_name][sel] * scale, color="0.15", lw=1.0, label="reference")
            ax.plot(t[sel], result[ach_name][sel] * scale, color="tab:red", lw=0.8, alpha=0.85,
                    label="achieved")
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label)
    axes[0, 0].legend(loc="upper right", fontsize=8)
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
