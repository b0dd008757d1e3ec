"""Identification signals (level, band, consistency, envelope) and the runner pass-through."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.errors import ConfigError
from shaketable.lab.excitation import check_envelope, make_excitation
from shaketable.lab.twin import simulate_keywords, twin_options
from shaketable.sim.config import load_config


@pytest.mark.parametrize("kind", ["white", "pink", "chirp"])
def test_excitation_level_band_and_rest(kind):
    exc = make_excitation(kind, band_hz=(1.0, 40.0), rms_m_s2=0.3, duration_s=20.0, seed=2)
    a = exc.a_m_s2
    assert np.sqrt(np.mean(a[exc.steady] ** 2)) == pytest.approx(0.3, rel=1e-9)
    spec = np.abs(np.fft.rfft(a)) ** 2
    f = np.fft.rfftfreq(a.size, exc.dt_s)
    inside = (f >= 0.7) & (f <= 52.0)  # the band with its roll-offs (10 %, chirp 30 %)
    assert spec[inside].sum() > 0.99 * spec.sum()
    # consistent triple (central differences err by (w dt)^2 / 6 = 1 % at 40 Hz), at rest
    v_num = np.gradient(exc.x_m, exc.dt_s)
    assert np.max(np.abs(v_num - exc.v_m_s)) < 0.02 * np.max(np.abs(exc.v_m_s))
    for s in (exc.x_m, exc.v_m_s, a):
        assert s[0] == 0.0 and s[-1] == 0.0
    if kind == "pink":  # PSD ~ 1/f: ten times less power per Hz a decade up
        lo = spec[(f > 2) & (f < 3)].mean()
        hi = spec[(f > 20) & (f < 30)].mean()
        assert 5 < lo / hi < 20


def test_excitation_refuses_what_the_table_cannot_play():
    cfg = load_config()
    exc = make_excitation("white", band_hz=(0.5, 50.0), rms_m_s2=8.0, duration_s=12.0)
    with pytest.raises(ConfigError, match="--rms 8"):
        check_envelope(exc, cfg, False)
    with pytest.raises(ConfigError, match="--duration"):
        make_excitation("white", band_hz=(0.1, 50.0), duration_s=10.0)
    with pytest.raises(ConfigError, match="--band"):
        make_excitation("white", band_hz=(10.0, 450.0))


def test_twin_keyword_pass_through():
    known = simulate_keywords()
    if "twin" in known:
        assert twin_options("realistic") == {"twin": "realistic"}
    else:
        assert twin_options("ideal") == {}  # today's only twin: nothing to pass
        with pytest.raises(ConfigError, match="--twin 'realistic'"):
            twin_options("realistic")
    assert twin_options(None, seed=None) == {}
    with pytest.raises(ConfigError, match="no such option"):
        twin_options(None, warp_drive=1)
