"""Drive iteration: it reduces the error on a linear plant; drives are consistent and at rest."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.signal import lfilter

from shaketable.errors import ConfigError
from shaketable.lab import iterate as it
from shaketable.lab.drive_file import Triple, read_drive, write_drive
from shaketable.lab.frf import FRF, h1_estimate
from shaketable.lab.spectral import consistent_triple

DT = 1e-3


def _target(n=5000, seed=3):
    rng = np.random.default_rng(seed)
    a = np.convolve(rng.standard_normal(n), np.hanning(40), "same")
    x, v, a = consistent_triple(a, DT, 0.5, ramp_s=0.5)
    return Triple(x, v, a, DT)


class _Result(dict):
    def __init__(self, acc, n):
        super().__init__(a_m_s2=acc)
        self.steps = n
        self.meta = {}


def test_iteration_reduces_the_error_on_a_linear_plant(tmp_path):
    b, a = [0.0, 0.7, 0.6], [1.0, -0.2]  # DC gain 1.6, a 1-2 sample lag, high-frequency droop
    calls = []

    class LinearPlant:  # a player (lab.player): where it plays, and one run per play
        @property
        def where(self):
            return {"played_on": "twin", "twin": "linear"}

        def play(self, drive, seed, meta=None):
            calls.append(seed)
            return _Result(lfilter(b, a, drive.a_m_s2), drive.n)

    # Identify the plant as identify would: white drive, H1.
    x = np.random.default_rng(1).standard_normal(40000)
    frf = h1_estimate(x, lfilter(b, a, x), DT, 1024)
    frf = FRF(frf.f_hz, frf.h, frf.coherence, frf.n_averages, (0.5, 100.0))
    target = _target()
    settings = it.IterationSettings(levels=(0.5, 1.0), iterations=3, stop_early=False,
                                    carry="scale")  # exact for a linear table
    out = it.iterate_drive(target, frf, None, settings, out_dir=tmp_path, seed=10,
                           drive_attrs={"target_name": "synthetic", "target_scale": 1.0},
                           player=LinearPlant())
    assert [h["level"] for h in out.history] == [0.5] * 4 + [1.0] * 4
    first, full = out.history[0], [h for h in out.history if h["level"] == 1.0]
    assert out.baseline["nrmse_acceleration_pct"] > 10  # the plant alone is far off
    # the regularised inverse does most of the work; iterating removes its bias
    assert first["nrmse_acceleration_pct"] < 0.2 * out.baseline["nrmse_acceleration_pct"]
    lv = [h["nrmse_acceleration_pct"] for h in out.history[:4]]
    assert lv[-1] < 0.5 * lv[0] and all(b < a for a, b in itertools.pairwise(lv))
    # a linear table: the drive found at half level, scaled, works at full level
    assert full[0]["nrmse_acceleration_pct"] < 1.1 * lv[-1]
    assert full[-1]["psa_within_10pct"] == 100.0
    assert abs(full[-1]["pga_ratio"] - 1.0) < 0.05
    # a new seed per pass, and each pass's drive saved in a file run --drive can read
    assert calls[1:] == list(range(10, 10 + len(out.history)))
    d = read_drive(full[-1]["drive"])
    assert d.target_name == "synthetic" and d.attrs["level"] == 1.0
    assert d.attrs["played_on"] == "twin" and d.attrs["twin"] == "linear"
    assert out.levels_completed == [0.5, 1.0] and out.stopped is None
    np.testing.assert_allclose(d.target.a_m_s2, target.a_m_s2)
    _assert_consistent(d.drive)


class _StopsAt:
    """A linear plant whose run number ``stop_at`` (1: the first) does not reach its end."""

    where = property(lambda self: {"played_on": "rig", "rig": "test"})

    def __init__(self, stop_at):
        self.stop_at, self.runs = stop_at, 0

    def play(self, drive, seed, meta=None):
        from shaketable.lab.player import PlaybackStoppedError

        self.runs += 1
        if self.runs == self.stop_at:
            raise PlaybackStoppedError("run stopped: rig_timeout", 3, {"run": self.runs})
        return _Result(lfilter([0.0, 0.9], [1.0], drive.a_m_s2), drive.n)


def _flat_frf():
    x = np.random.default_rng(1).standard_normal(40000)
    frf = h1_estimate(x, lfilter([0.0, 0.9], [1.0], x), DT, 1024)
    return FRF(frf.f_hz, frf.h, frf.coherence, frf.n_averages, (0.5, 100.0))


def test_a_stopped_run_ends_the_iteration_keeping_the_passes_done(tmp_path):
    settings = it.IterationSettings(levels=(0.5, 1.0), iterations=1, stop_early=False)
    # runs: 1 the target as it is, 2-3 level 0.5, 4 level 1.0's first pass (stops)
    out = it.iterate_drive(_target(), _flat_frf(), None, settings, out_dir=tmp_path,
                           player=_StopsAt(4))
    assert out.stopped == "run stopped: rig_timeout" and out.stop.exit_code == 3
    assert out.levels_completed == [0.5]
    assert [(h["level"], h["pass"]) for h in out.history] == [(0.5, 0), (0.5, 1)]
    assert out.best_drive is not None and 0 <= out.best_pass < 2
    assert sorted(p.name for p in tmp_path.glob("drive_*.h5")) == ["drive_L0.5_0.h5",
                                                                  "drive_L0.5_1.h5"]
    assert read_drive(tmp_path / "drive_L0.5_0.h5").attrs["played_on"] == "rig"


def test_a_level_the_operator_declines_is_not_played():
    asked = []

    def confirm(level):
        asked.append(level)
        return level < 1.0

    plant = _StopsAt(0)
    settings = it.IterationSettings(levels=(0.5, 1.0), iterations=1, stop_early=False)
    out = it.iterate_drive(_target(), _flat_frf(), None, settings, player=plant,
                           before_level=confirm)
    assert asked == [0.5, 1.0] and out.levels_completed == [0.5]
    assert "level 1 not played" in out.stopped and out.stop is None
    assert plant.runs == 3  # the target as it is and level 0.5's two passes, nothing after


def _assert_consistent(tr: Triple) -> None:
    """v is the derivative of x and a of v (central differences), and the ends are at rest."""
    v_num = np.gradient(tr.x_m, DT)
    a_num = np.gradient(tr.v_m_s, DT)
    assert np.max(np.abs(v_num - tr.v_m_s)[1:-1]) < 1e-3 * np.max(np.abs(tr.v_m_s))
    assert np.max(np.abs(a_num - tr.a_m_s2)[1:-1]) < 1e-2 * np.max(np.abs(tr.a_m_s2))
    for s in (tr.x_m, tr.v_m_s, tr.a_m_s2):
        assert abs(s[0]) < 1e-9 * max(1.0, np.max(np.abs(s))) and abs(s[-1]) < 1e-6


def test_consistent_triple_is_consistent_and_at_rest():
    tr = _target(6000, seed=5)
    _assert_consistent(tr)
    assert np.max(np.abs(tr.x_m)) > 0  # not a trivial zero series


def test_settings_reject_bad_input():
    for kw, needle in (({"levels": (0.5, 0.25)}, "--levels"), ({"levels": (1.5,)}, "--levels"),
                       ({"iterations": -1}, "--iterations"), ({"gain": 0.0}, "--gain"),
                       ({"eps": 2.0}, "--eps")):
        with pytest.raises(ConfigError, match=needle):
            it.IterationSettings(**kw)


def test_drive_file_round_trip_and_bad_files(tmp_path):
    tr = _target(1000)
    p = write_drive(tmp_path / "d.h5", tr, tr.scaled(2.0), target_name="rec", target_scale=0.3)
    d = read_drive(p)
    assert d.target_scale == 0.3 and d.drive.n == 1000
    np.testing.assert_allclose(d.target.x_m, 2.0 * tr.x_m)
    (tmp_path / "bad.h5").write_text("not hdf5")
    with pytest.raises(ConfigError, match="cannot be read"):
        read_drive(tmp_path / "bad.h5")
    with pytest.raises(ConfigError, match="not found"):
        read_drive(tmp_path / "missing.h5")


def test_an_interrupt_between_runs_keeps_the_passes_done_exit_130():
    class Interrupted(_StopsAt):
        def play(self, drive, seed, meta=None):
            if self.runs == 2:
                raise KeyboardInterrupt  # what cli.main makes of SIGINT and SIGTERM
            return super().play(drive, seed, meta)

    settings = it.IterationSettings(levels=(0.5, 1.0), iterations=1, stop_early=False)
    out = it.iterate_drive(_target(), _flat_frf(), None, settings, player=Interrupted(0))
    assert "interrupted" in out.stopped and out.stop.exit_code == 130
    assert len(out.history) == 1 and out.levels_completed == []
