"""The campaign's summary figure: the distribution of each error over runs, per configuration."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

# A panel whose positive values span more than this ratio is drawn on log10 of them: a run a
# limit switch stopped can be 1e5 times worse than a completed one, and a linear axis would
# flatten every completed run onto zero.
LOG_SPAN = 100.0


def error_distributions(df, configs: list[str], metrics: list[tuple[str, str]], path: Path,
                        title: str) -> Path:
    """Violins (the shape) with box plots inside (median, quartiles), one panel per metric."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 4.6), squeeze=False)
    for ax, (key, label) in zip(axes[0], metrics, strict=True):
        data = [df.loc[df["config"] == c, key].dropna().to_numpy(float) for c in configs]
        pos = [i + 1 for i, d in enumerate(data) if d.size]
        shown = [d for d in data if d.size]
        every = np.concatenate(shown) if shown else np.zeros(0)
        if every.size and every.min() > 0 and every.max() > LOG_SPAN * every.min():
            shown = [np.log10(d) for d in shown]
            ax.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(
                lambda v, _: f"{10 ** v:.3g}"))
            label = f"{label} (log scale)"
        if shown:
            if all(np.ptp(d) > 0 for d in shown):
                ax.violinplot(shown, positions=pos, showextrema=False)
            ax.boxplot(shown, positions=pos, widths=0.25, showfliers=True,
                       flierprops={"markersize": 3})
        ax.set_xticks(range(1, len(configs) + 1), configs, rotation=35, ha="right")
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
