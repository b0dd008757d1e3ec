"""The figures: a colour-blind-safe palette with line styles that tell every series apart, the
reference on top, the lab's band shown."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from matplotlib.colors import to_hex

from shaketable.experiment.result import RunResult
from shaketable.metrics.band import DEFAULT_BAND_HZ
from shaketable.report import plots
from shaketable.report.palette import OKABE_ITO, series_style


@pytest.fixture
def figures(monkeypatch):
    """The figures the plot functions make, kept open instead of closed."""
    kept, close = [], plots.plt.close
    monkeypatch.setattr(plots.plt, "close", kept.append)
    yield kept
    for fig in kept:
        close(fig)


def _style(line) -> tuple[str, str]:
    return to_hex(line.get_color()), str(line.get_linestyle())


def _band_span(ax, lo: float, hi: float) -> bool:
    spans = [p.get_x() for p in ax.patches] + [p.get_x() + p.get_width() for p in ax.patches]
    return any(np.isclose(x, lo) for x in spans) and any(np.isclose(x, hi) for x in spans)


def test_series_styles_are_distinct_and_okabe_ito():
    styles = [series_style(i) for i in range(30)]
    assert len({(s["color"], str(s["ls"])) for s in styles}) == 30
    assert all(s["color"] in OKABE_ITO for s in styles)
    assert all(a["color"] != b["color"] and a["ls"] != b["ls"]
               for a, b in itertools.pairwise(styles))


def test_spectra_of_nine_configurations(tmp_path, figures):
    periods = np.logspace(-2, 1, 60)
    ref = 1 + np.sin(periods)
    spectra = {f"C{i}": {"periods_s": periods, "psa_reference_m_s2": ref,
                         "psa_achieved_m_s2": ref * (1 + 0.01 * i)} for i in range(9)}
    plots.spectra_figure(spectra, tmp_path / "s.png", "t")
    (ax,) = figures[0].axes
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    series = [lines[f"C{i}"] for i in range(9)]
    assert len({_style(ln) for ln in series}) == 9  # no colour and style pair repeated
    assert lines["reference"].get_zorder() > max(ln.get_zorder() for ln in series)
    assert _band_span(ax, 1 / DEFAULT_BAND_HZ[1], 1 / DEFAULT_BAND_HZ[0])
    assert "lab's band 0.1-33 Hz" in " ".join(t.get_text() for t in ax.get_legend().texts)


def test_tracking_reference_on_top_and_the_lab_band_signal(tmp_path, figures):
    n = 6000
    t = np.arange(n) * 1e-3
    slow = np.sin(2 * np.pi * 1.0 * t)
    rattle = 4 * np.sin(2 * np.pi * 200 * t)  # what hid the reference
    sig = {"t_s": t, "x_ref_m": slow, "x_m": slow, "v_ref_m_s": slow, "v_m_s": slow,
           "a_ref_m_s2": slow, "a_m_s2": slow + rattle}
    plots.tracking_figure(RunResult(sig, {"motion": "m"}), tmp_path / "tracking.png")
    acc = figures[0].axes[4]  # full-record acceleration panel
    lines = {ln.get_label(): ln for ln in acc.get_lines()}
    ref, raw = lines["reference"], lines["achieved"]
    banded = lines["achieved in the lab's band 0.1-33 Hz"]
    assert ref.get_zorder() > max(raw.get_zorder(), banded.get_zorder())
    assert _style(raw) != _style(banded) and to_hex(ref.get_color()) == "#000000"
    # the band-passed achieved acceleration is the slow motion's, the rattle gone
    from shaketable.metrics.band import bandpass

    inner = slice(500, -500)  # away from the filter's edge transients
    assert np.max(np.abs(banded.get_ydata()[inner] - bandpass(slow, 1e-3)[inner])) < 1e-3


def test_comparison_reference_on_top(tmp_path, figures):
    t = np.arange(3000) * 1e-3
    one = {k: np.sin(t) for k in ("x_ref_m", "x_m", "v_ref_m_s", "v_m_s", "a_ref_m_s2",
                                   "a_m_s2")}
    signals = {name: {"t_s": t, **one} for name in ("PID", "FSMC+AUKF", "TVC")}
    plots.comparison_figure(signals, tmp_path / "c.png", "t")
    for ax in figures[0].axes:
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        assert lines["reference"].get_zorder() > max(
            ln.get_zorder() for k, ln in lines.items() if k != "reference")
        assert len({_style(lines[n]) for n in signals}) == 3
