"""The figures' colours and line styles: the Okabe-Ito palette, safe for colour-blind readers
(Okabe and Ito, "Color Universal Design", 2008; Wong, Nature Methods 8, 441, 2011), each series
also told apart by its line style so that a grey-scale print still separates them; the
reference in black on top of everything; the lab's band marked by its edges."""

from __future__ import annotations

from typing import Any

# Okabe-Ito without black (the reference's) and yellow (unreadable on white).
OKABE_ITO: tuple[str, ...] = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00",
                              "#56B4E9")
LINE_STYLES: tuple[Any, ...] = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)))
REFERENCE: dict[str, Any] = {"color": "black", "lw": 1.2, "zorder": 5, "label": "reference"}
BAND_EDGE: dict[str, Any] = {"color": "#E69F00", "ls": "--", "lw": 1.0, "zorder": 1}
OUTSIDE_SHADE: dict[str, Any] = {"color": "0.5", "alpha": 0.12, "zorder": 0, "lw": 0}


def series_style(i: int) -> dict[str, Any]:
    """Colour and line style of the ``i``-th series: no two of the first 30 share both, and
    consecutive ones differ in both."""
    return {"color": OKABE_ITO[i % len(OKABE_ITO)],
            "ls": LINE_STYLES[(i + i // len(OKABE_ITO)) % len(LINE_STYLES)]}


def mark_band(ax: Any, lo: float, hi: float, label: str) -> None:
    """Mark the band ``lo``..``hi`` of ``ax``'s x axis: its edges dashed, outside it shaded
    grey, the axis limits kept. When the axis lies wholly inside the band the legend says so
    rather than show an edge that is not drawn."""
    x0, x1 = ax.get_xlim()
    edges = [e for e in (lo, hi) if x0 < e < x1]
    for i, edge in enumerate(edges):
        ax.axvline(edge, label=label if i == 0 else None, **BAND_EDGE)
    for a, b in ((x0, min(lo, x1)), (max(hi, x0), x1)):
        if a < b:
            ax.axvspan(a, b, **OUTSIDE_SHADE)
    if not edges and lo <= x0 and x1 <= hi:
        ax.plot([], [], label=f"{label}: every one shown", **BAND_EDGE)
    ax.set_xlim(x0, x1)


def lab_band_label(band_hz: tuple[float, float]) -> str:
    """"lab's band 0.1-33 Hz", the legend's name of the band the acceleration is judged in."""
    return f"lab's band {band_hz[0]:g}-{band_hz[1]:g} Hz"
