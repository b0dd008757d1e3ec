"""The figures: a colour-blind-safe palette with line styles that tell every series apart, the
reference on top, the lab's band shown."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from matplotlib.colors import to_hex

from shaketable.figures import plots
from shaketable.figures.palette import OKABE_ITO, series_style
from shaketable.metrics.band import DEFAULT_BAND_HZ
from shaketable.sim.result import RunResult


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
    # the periods 0.01-10 s: 1/33 s is an edge drawn, 10 s the axis's end
    edges = [ln.get_xdata()[0] for ln in ax.get_lines()
             if ln.get_label().startswith("periods of the lab's band 0.1-33 Hz")]
    assert np.allclose(edges, [1 / DEFAULT_BAND_HZ[1]])
    shaded = [(p.get_x(), p.get_x() + p.get_width()) for p in ax.patches]
    assert any(np.isclose(b, 1 / DEFAULT_BAND_HZ[1]) for _, b in shaded)  # below 1/33 s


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


def test_comparison_draws_a_run_stopped_early_on_its_own_time(tmp_path, figures):
    t = np.arange(3000) * 1e-3
    full = {k: np.sin(t) for k in ("x_ref_m", "x_m", "v_ref_m_s", "v_m_s", "a_ref_m_s2",
                                    "a_m_s2")}
    cut = 1800  # a limit switch stopped this one at 1.8 s
    signals = {"FSMC+AUKF, paper's load feedback": {"t_s": t[:cut],
                                                     **{k: v[:cut] for k, v in full.items()}},
               "FSMC+AUKF": {"t_s": t, **full}}
    plots.comparison_figure(signals, tmp_path / "c.png", "t")
    lines = {ln.get_label(): ln for ln in figures[0].axes[0].get_lines()}
    stopped = lines["FSMC+AUKF, paper's load feedback (stopped at 1.8 s)"]
    assert stopped.get_xdata().size == cut
    assert lines["reference"].get_xdata().size == t.size  # the longest run's reference


def test_frf_lines_are_labelled_and_the_lab_band_marked(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from shaketable.lab import plots as lab_plots
    from shaketable.lab.frf import FRF

    kept, close = [], plots.plt.close
    monkeypatch.setattr(plots.plt, "close", kept.append)  # lab/plots.py's pyplot is the same
    f = np.arange(1025) * 0.25
    frf = FRF(f, np.ones(f.size, complex), np.full(f.size, 0.95), 27, (0.5, 100.0))
    ident = SimpleNamespace(
        excitation=SimpleNamespace(band_hz=(0.5, 100.0), name="white 0.5-100 Hz"),
        frf_a=frf, frf_x=frf, usable_band_hz=(0.73, 99.85), resonances_hz=[14.4],
        antiresonances_hz=[5.13], coherence_threshold=0.8, run={"controller": "pid"})
    lab_plots.frf_figure(ident, tmp_path / "frf.png")
    try:
        labels = [t.get_text() for t in kept[0].axes[0].get_legend().texts]
    finally:
        for fig in kept:
            close(fig)
    assert "resonance 14.40 Hz" in labels and "antiresonance 5.13 Hz" in labels
    assert "lab's band 0.1-33 Hz" in labels
