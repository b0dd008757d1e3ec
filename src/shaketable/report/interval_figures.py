"""The rankings as figures: paired differences against the baseline with their 95 % intervals
(a forest plot per metric and case), and each configuration's mean with its interval as
grouped bars."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

from shaketable.report.matrix import Claim, relative_difference

if TYPE_CHECKING:
    import pandas as pd

# Okabe and Ito's colour-blind-safe palette: better blue, worse vermilion, tied grey; the marker
# says the same (filled: resolved, open: the interval covers 0).
BETTER, WORSE, TIED = "#0072B2", "#D55E00", "#7f7f7f"
# Grouped bars: one hue per configuration, in the definition's order.
CYCLE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442",
         "#000000")
# A panel whose differences reach beyond this many per cent (a run stopped by a limit switch
# makes thousands) is drawn on a symmetric log axis, linear within SYMLOG_LINEAR of 0.
SYMLOG_ABOVE = 1000.0
SYMLOG_LINEAR = 100.0
# Bars whose means span more than this ratio are drawn on a log axis (PID's displacement error
# is thirty times the filters').
LOG_SPAN = 30.0


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def forest_figure(cases: list[tuple[str, pd.DataFrame]], configs: list[str], baseline: str,
                  claims: tuple[Claim, ...], path: Path) -> Path:
    """The forest plot: each configuration's paired difference against the baseline.

    Parameters
    ----------
    cases : list of (str, pandas.DataFrame)
        Each case's label and its runs (a row per run, as matrix.relative_difference takes).
    configs : list of str
        The configurations, in the order to draw them (the baseline is left out).
    baseline : str
        The reference: differences are in % of its mean (a share's in percentage points).
    claims : tuple of Claim
        A panel column each.
    path : Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``: a panel per case (row) and metric (column), the 95 % interval as a line,
        filled where it excludes 0, blue where better and vermilion where worse.
    """
    others = [c for c in configs if c != baseline]
    fig, axes = plt.subplots(len(cases), len(claims), squeeze=False, sharey=True,
                             figsize=(2.6 * len(claims) + 1.8, 0.32 * len(others) * len(cases)
                                      + 1.1 * len(cases) + 0.4))
    y = np.arange(len(others))[::-1]
    for row, (case, runs) in enumerate(cases):
        for col, claim in enumerate(claims):
            ax = axes[row, col]
            ax.axvline(0.0, color="0.3", lw=0.8)
            reach = 0.0
            for yi, name in zip(y, others, strict=True):
                d = relative_difference(runs, claim, name, baseline)
                if d is None or d.estimate is None:
                    ax.text(0.02, yi, "n/a", va="center", fontsize=7, color=TIED,
                            transform=ax.get_yaxis_transform())
                    continue
                colour = {"a better": BETTER, "b better": WORSE}.get(d.verdict, TIED)
                if d.low is not None and d.high is not None:
                    ax.plot([d.low, d.high], [yi, yi], color=colour, lw=1.6)
                reach = max(reach, *(abs(v) for v in (d.estimate, d.low, d.high)
                                     if v is not None))
                filled = d.verdict in ("a better", "b better")
                ax.plot(d.estimate, yi, "o", color=colour, ms=5,
                        mfc=colour if filled else "white")
            if reach > SYMLOG_ABOVE:
                ax.set_xscale("symlog", linthresh=SYMLOG_LINEAR)
            else:
                ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(5))
            ax.grid(axis="x", alpha=0.3)
            if row == 0:
                ax.set_title(claim.header, fontsize=9)
            if row == len(cases) - 1:
                ax.set_xlabel("pp vs " + baseline if claim.points else f"% of {baseline}",
                              fontsize=8)
            ax.tick_params(labelsize=7)
        axes[row, 0].set_yticks(y, others, fontsize=7)
        axes[row, 0].set_ylabel(case, fontsize=8)
    return _save(fig, path)


def bars_figure(cases: list[tuple[str, pd.DataFrame]], configs: list[str],
                claims: tuple[Claim, ...], path: Path) -> Path:
    """The means as grouped bars.

    Parameters
    ----------
    cases, configs, claims, path
        As forest_figure's.

    Returns
    -------
    Path
        ``path``: a panel per metric, the cases as groups, a bar per configuration (its mean
        over runs) with its 95 % bootstrap interval (metrics/statistics.py) as a whisker.
    """
    from shaketable.metrics.statistics import bootstrap_mean, resampling

    fig, axes = plt.subplots(1, len(claims), squeeze=False,
                             figsize=(2.9 * len(claims) + 0.6, 3.6))
    width = 0.8 / max(len(configs), 1)
    for ax, claim in zip(axes[0], claims, strict=True):
        means = []
        for i, name in enumerate(configs):
            m, lo, hi = [], [], []
            for _, runs in cases:
                sel = runs[runs["config"] == name] if claim.key in runs.columns else runs[:0]
                vals = sel[claim.key].to_numpy(float) if len(sel) else np.zeros(0)
                if not np.isfinite(vals).any():
                    m.append(np.nan), lo.append(np.nan), hi.append(np.nan)
                    continue
                iv = bootstrap_mean(vals, **resampling(sel["record"].to_numpy()))
                m.append(iv.estimate)
                lo.append(iv.estimate - iv.low if np.isfinite(iv.low) else np.nan)
                hi.append(iv.high - iv.estimate if np.isfinite(iv.high) else np.nan)
            x = np.arange(len(cases)) + (i - (len(configs) - 1) / 2) * width
            yerr = np.nan_to_num(np.array([lo, hi]))
            ax.bar(x, m, width, color=CYCLE[i % len(CYCLE)], label=name, yerr=yerr,
                   error_kw={"lw": 0.8, "capsize": 1.5})
            means += [v for v in m if np.isfinite(v) and v > 0]
        if means and max(means) > LOG_SPAN * min(means):
            ax.set_yscale("log")
        ax.set_xticks(range(len(cases)), [c for c, _ in cases], fontsize=7, rotation=20,
                      ha="right")
        ax.set_title(claim.header, fontsize=9)
        ax.set_ylabel(claim.unit, fontsize=8)
        ax.tick_params(axis="y", labelsize=7)
        ax.grid(axis="y", alpha=0.3)
    axes[0, -1].legend(fontsize=6, loc="center left", bbox_to_anchor=(1.0, 0.5))
    return _save(fig, path)
