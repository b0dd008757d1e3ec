"""Signals streamed to signals.h5 during the run: the same values, metrics and files as the
in-memory run, bounded memory, and a file that opens after any interruption."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from shaketable.output import stream
from shaketable.output.stream import SignalWriter
from shaketable.sim.config import load_config
from shaketable.sim.faults import parse_fault
from shaketable.sim.loop import SIGNALS
from shaketable.sim.runner import simulate

# A buffer much shorter than the runs and not a multiple of the HDF5 chunk: many appends, each
# starting inside a chunk, and camera exposures straddling them.
SMALL_BUFFER = 777


@pytest.fixture(scope="module")
def cfg():
    return load_config()


def _sine(duration_s: float, amplitude_m: float = 0.01, f_hz: float = 1.0):
    t = np.arange(0.0, duration_s, 1e-3)
    x = amplitude_m * np.clip(t / 0.5, 0, 1) * np.sin(2 * np.pi * f_hz * t)
    v = np.gradient(x, 1e-3)
    return SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=np.gradient(v, 1e-3))


def _same_meta(a: dict, b: dict) -> None:
    drop = {"wall_time_s", "estimator_object"}
    assert {k: v for k, v in a.items() if k not in drop} == {
        k: v for k, v in b.items() if k not in drop}


def _streamed(tmp_path: Path, ref, cfg, **kw):
    w = SignalWriter(tmp_path / "signals.h5", SIGNALS, buffer_steps=SMALL_BUFFER)
    return w, simulate(ref, cfg, sink=w, **kw)


@pytest.mark.parametrize("kw", [
    {},
    {"controller": "fsmc", "estimator": "aukf", "structure": True, "seed": 3,
     "faults": [parse_fault("freeze:linear_encoder@1+0.5")]},
    {"controller": "smc", "estimator": "ukf", "camera": "rendered", "seed": 2},
], ids=["pid", "fsmc-aukf-fault", "smc-ukf-rendered"])
@pytest.mark.slow
def test_streamed_run_equals_the_in_memory_run(tmp_path, cfg, kw):
    ref = _sine(2.5)
    mem = simulate(ref, cfg, **kw)
    w, streamed = _streamed(tmp_path, ref, cfg, **kw)
    with w:
        assert w.length == mem.steps == 2500  # appended in ceil(2500 / 521) blocks
        for name in SIGNALS:
            np.testing.assert_array_equal(streamed[name], mem[name], err_msg=name)
        _same_meta(streamed.meta, mem.meta)
        w.finish(streamed.meta)
    with h5py.File(tmp_path / "signals.h5") as h5:
        assert sorted(h5) == sorted(SIGNALS)
        for name in SIGNALS:
            np.testing.assert_array_equal(h5[name][...], mem[name], err_msg=name)
        assert h5["x_m"].attrs["unit"] == "m" and bool(h5.attrs["partial"]) is False
        assert h5.attrs["steps"] == 2500


def test_streamed_limit_switch_stop(tmp_path, cfg):
    """The safety stop reads the log's last column, wherever the buffer then starts."""
    t = np.arange(0.0, 4.0, 1e-3)
    x = 0.12 * np.clip(t / 3.0, 0, 1)  # a ramp beyond the 90 mm switches
    ref = SimpleNamespace(x_m=x, v_m_s=np.gradient(x, 1e-3), a_m_s2=np.zeros_like(x))
    mem = simulate(ref, cfg)
    w, streamed = _streamed(tmp_path, ref, cfg)
    with w:
        assert "limit switch" in streamed.meta["safety_stop"]
        _same_meta(streamed.meta, mem.meta)
        assert w.length == mem.steps > SMALL_BUFFER
        np.testing.assert_array_equal(streamed["x_m"], mem["x_m"])


def test_interrupt_between_appends_keeps_every_step(tmp_path, cfg):
    def interrupt(k, n):
        if k > 1800:
            raise KeyboardInterrupt

    w, r = _streamed(tmp_path, _sine(3.0), cfg, progress=interrupt)
    with w:
        assert r.meta["interrupted"] and r.meta["partial"]
        assert w.length == r.steps and 1800 < r.steps < 3000
        np.testing.assert_array_equal(r["t_s"], np.arange(r.steps) * 1e-3)


def test_set_signals_are_written_by_finish(tmp_path, cfg):
    """``lab.drive_file.retarget`` replaces the reference and adds drive_*; finish writes both."""
    w, r = _streamed(tmp_path, _sine(1.0), cfg)
    with w:
        played = r["x_ref_m"]
        r.signals["drive_x_m"] = played
        r.signals["x_ref_m"] = np.zeros(r.steps)
        assert list(r.signals)[-1] == "drive_x_m" and len(r.signals) == len(SIGNALS) + 1
        w.finish(r.meta)
    with h5py.File(tmp_path / "signals.h5") as h5:
        np.testing.assert_array_equal(h5["drive_x_m"][...], played)
        assert not h5["x_ref_m"][...].any() and h5["drive_x_m"].attrs["unit"] == "m"


def test_announcement_only_for_large_files(tmp_path):
    assert stream.announcement(len(SIGNALS), 44_001, tmp_path) is None  # a 40 s run
    line = stream.announcement(len(SIGNALS), 7_200_000, tmp_path / "r")  # two hours
    assert line is not None and f"{len(SIGNALS)} signals x 7,200,000 steps" in line
    raw_gb = len(SIGNALS) * 7_200_000 * 8 / 1e9
    assert f"{raw_gb:.1f} GB uncompressed" in line and str(tmp_path / "r") in line


def test_envelope_keeps_every_bins_extremes():
    from shaketable.figures.plots import envelope

    rng = np.random.default_rng(0)
    t = np.arange(100_003) * 1e-3
    y = rng.standard_normal(t.size)
    y[500] = 9.0
    y[70_000] = -9.0
    y[1000:1100] = np.nan
    te, ye = envelope(t, y, bins=1000)
    assert te.size <= 2000 and np.all(np.diff(te) >= 0)  # in time order
    assert np.nanmax(ye) == 9.0 and np.nanmin(ye) == -9.0
    # Each value drawn is a sample of the signal at its own time.
    k = np.round(te / 1e-3).astype(int)
    finite = np.isfinite(ye)
    np.testing.assert_array_equal(ye[finite], y[k[finite]])


# ---------------------------------------------------------------------------------------------
# the command: the folder streamed equals the one written from memory


def _cli_main(args: list[str]) -> None:
    from shaketable.cli.main import main

    try:
        main(args)
    except SystemExit as exc:
        assert exc.code in (0, None), exc.code


@pytest.mark.slow
def test_run_folder_equals_the_in_memory_write(tmp_path, monkeypatch):
    """`shaketable run` (streamed, many appends) against simulate + write_run of the same run."""
    from shaketable.cli.run import run_summary
    from shaketable.output.files import write_run
    from shaketable.params import to_mapping
    from shaketable.sim.reference import prepare_reference

    monkeypatch.setattr(stream, "BUFFER_STEPS", SMALL_BUFFER)
    out = tmp_path / "streamed"
    args = ["--duration", "3", "--controller", "fsmc", "--estimator", "ekf", "--seed", "5",
            "--fault", "freeze:accelerometer@1+0.5"]
    _cli_main(["run", *args, "--no-plot", "--out", str(out)])

    cfg = load_config()
    prep = prepare_reference("kobe", cfg, duration_s=3.0)
    twin = {"twin": "realistic", "plant_seed": None,
            "faults": [parse_fault("freeze:accelerometer@1+0.5")]}
    mem = simulate(prep.reference, cfg, controller="fsmc", estimator="ekf", seed=5,
                   meta={"motion": prep.motion, "scale_factor": prep.scale_factor,
                         "binding_limit": prep.binding_limit}, **twin)
    summary = run_summary(mem, prep, "fsmc", "ekf", False, 5, "model", 1.0, cfg, twin, 0.0,
                          out)
    write_run(mem, tmp_path / "memory", summary, to_mapping(cfg), plot=False)

    with h5py.File(out / "signals.h5") as a, h5py.File(tmp_path / "memory" / "signals.h5") as b:
        assert sorted(a) == sorted(b)
        for name in b:
            np.testing.assert_array_equal(a[name][...], b[name][...], err_msg=name)
            assert dict(a[name].attrs) == dict(b[name].attrs)
        assert a["x_m"].chunks == (stream.CHUNK_STEPS,)  # really the streamed file
        drop = {"wall_time_s"}
        assert ({k: v for k, v in a.attrs.items() if k not in drop}
                == {k: v for k, v in b.attrs.items() if k not in drop})
    got = json.loads((out / "metrics.json").read_text())
    want = json.loads((tmp_path / "memory" / "metrics.json").read_text())
    for m in (got, want):
        m.pop("wall_time_s")
    assert list(got) == list(want) and got == want


# ---------------------------------------------------------------------------------------------
# a kill between appends: the temporary folder's signals.h5 opens, marked partial


@pytest.mark.slow
def test_sigkill_after_an_append_leaves_an_openable_partial_file(tmp_path):
    """The process stops after its first append (folders.test_pause) and is killed there."""
    markers = tmp_path / "markers"
    markers.mkdir()
    out = tmp_path / "r"
    env = {**os.environ, "SHAKETABLE_TEST_PAUSE": "chunk",
           "SHAKETABLE_TEST_PAUSE_DIR": str(markers)}
    # Kobe played at half speed: 84 s, more than one buffer of 65,536 steps.
    p = subprocess.Popen([sys.executable, "-m", "shaketable.cli.main", "run", "--time-scale",
                          "0.5", "--no-plot", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 240.0  # a guard against a hung child, not a measurement
    while not (markers / "chunk").exists():
        if p.poll() is not None:
            pytest.fail(f"exited ({p.returncode}) before its first append: {p.communicate()[1]}")
        if time.monotonic() > deadline:
            p.kill()
            pytest.fail("never appended")
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.communicate(timeout=300)  # a guard against a hung process
    assert not out.exists()  # never moved into place: no folder claims to be a result
    (tmp,) = tmp_path.glob(".r.tmp-*")
    with h5py.File(tmp / "signals.h5") as h5:
        assert bool(h5.attrs["partial"]) is True
        assert h5["x_m"].shape == (stream.BUFFER_STEPS,)
        np.testing.assert_array_equal(h5["t_s"][...], np.arange(stream.BUFFER_STEPS) * 1e-3)
        assert np.all(np.isfinite(h5["x_m"][...]))


@pytest.mark.slow
def test_sigterm_after_appends_keeps_the_partial_folder(tmp_path):
    """SIGTERM mid-run after an append: the appended steps and the buffer's rest, all kept."""
    markers = tmp_path / "markers"
    markers.mkdir()
    out = tmp_path / "r"
    env = {**os.environ, "SHAKETABLE_TEST_PAUSE": "chunk",
           "SHAKETABLE_TEST_PAUSE_DIR": str(markers)}
    p = subprocess.Popen([sys.executable, "-m", "shaketable.cli.main", "run", "--time-scale",
                          "0.5", "--no-plot", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 240.0
    while not (markers / "chunk").exists():
        if p.poll() is not None or time.monotonic() > deadline:
            p.kill()
            pytest.fail(f"never appended: {p.communicate()[1]}")
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "partial results kept" in err and "Traceback" not in err
    assert "Exception ignored" not in err
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["partial"] is True and metrics["steps"] == stream.BUFFER_STEPS
    with h5py.File(out / "signals.h5") as h5:
        assert h5["x_m"].shape == (metrics["steps"],) and bool(h5.attrs["partial"]) is True
    assert sorted(q.name for q in tmp_path.iterdir()) == ["markers", "r"]


def test_the_bar_shows_the_writing_instead_of_standing_at_100_percent():
    from shaketable.cli.run import _Bar

    with _Bar("kobe", 1000, compiling=True) as bar:
        assert bar.progress.line().startswith("run kobe: compiling the loop's kernels")
        bar.loop(1000, 1000)
        assert "simulating 1,000/1,000 steps (100 %)" in bar.progress.line()
        bar.writing("tracking.png", 2, 4)
        assert "writing tracking.png 2/4 files (50 %)" in bar.progress.line()


@pytest.fixture
def sigint_raises():
    """SIGINT raising KeyboardInterrupt, as in a terminal, whoever launched the tests (a shell's
    background job inherits it ignored)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_an_interrupt_during_an_append_arrives_after_it(tmp_path, sigint_raises):
    """Ctrl-C while the datasets grow: the append completes, then the interrupt is raised."""

    class Interrupting:
        def __init__(self, ds: h5py.Dataset) -> None:
            self.ds = ds

        def resize(self, shape: tuple[int]) -> None:
            os.kill(os.getpid(), signal.SIGINT)  # held by the kernel until the append ends
            time.sleep(0.05)
            self.ds.resize(shape)

        def __setitem__(self, key, value) -> None:
            self.ds[key] = value

    w = SignalWriter(tmp_path / "signals.h5", ("a", "b", "c"), buffer_steps=512)
    with w:
        w._datasets = [Interrupting(ds) if i == 0 else ds for i, ds in enumerate(w._datasets)]
        with pytest.raises(KeyboardInterrupt):
            w.append(np.arange(30.0).reshape(3, 10))
        assert w.length == 10
    with h5py.File(tmp_path / "signals.h5") as h5:
        for i, name in enumerate("abc"):
            np.testing.assert_array_equal(h5[name][...], np.arange(10.0) + 10 * i)


@pytest.mark.slow
def test_a_long_exposure_straddling_appends(tmp_path, cfg):
    """A slow camera (2 frames/s, 0.4 s exposures): the buffer keeps each exposure whole."""
    import dataclasses

    slow = dataclasses.replace(cfg, camera=dataclasses.replace(cfg.camera, fps=2.0,
                                                               exposure_s=0.4))
    ref = _sine(3.0)
    mem = simulate(ref, slow, estimator="ekf")
    w, streamed = _streamed(tmp_path, ref, slow, estimator="ekf")
    with w:
        assert np.isfinite(mem["cam_x_m"]).sum() >= 4
        for name in ("cam_x_m", "x_hat_m", "x_m"):
            np.testing.assert_array_equal(streamed[name], mem[name], err_msg=name)
