"""Processing: at rest at both ends, a/v/x mutually consistent, PGA kept, integration exact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shaketable.errors import ConfigError, MotionError
from shaketable.motions import load
from shaketable.motions.processing import DEFAULTS, Reference, process
from shaketable.motions.readers import GroundMotion
from shaketable.units import G

SHARED = Path(__file__).parents[2] / ".." / "shared" / "motions"
RECORDS = {
    "kobe-jma": SHARED / "RSN1106_KOBE_KJM000.AT2",
    "chalfant": SHARED / "RSN558_CHALFANT.A_A-ZAK270.AT2",
}


def record(key: str) -> GroundMotion:
    if key in RECORDS:
        path = RECORDS[key]
        if not path.is_file():
            pytest.skip(f"shared record {path.name} not available (expected in {SHARED.resolve()})")
        return load(path)
    return load(key)


ALL = ["kobe-jma", "chalfant", "kobe", "northridge-mul279", "chi-chi-tcu045-n"]
CASES = [pytest.param(k, marks=pytest.mark.shared_records) if k in RECORDS else k for k in ALL]


@pytest.fixture(scope="module")
def refs() -> dict[str, tuple[GroundMotion, Reference]]:
    out = {}
    for key in ALL:
        try:
            gm = record(key)
        except pytest.skip.Exception:
            continue
        out[key] = (gm, process(gm))
    return out


def _get(refs: dict, key: str) -> tuple[GroundMotion, Reference]:
    if key not in refs:
        pytest.skip(f"record {key} not available")
    return refs[key]


@pytest.mark.parametrize("key", CASES)
def test_starts_and_ends_at_rest(refs: dict, key: str) -> None:
    _, ref = _get(refs, key)
    assert ref.dt_s == pytest.approx(1e-3)
    for arr, peak in ((ref.x_m, ref.pgd_m), (ref.v_m_s, ref.pgv_m_s), (ref.a_m_s2, ref.pga_m_s2)):
        assert abs(arr[0]) < 1e-9 * peak + 1e-12
        assert abs(arr[-1]) < 1e-9 * peak + 1e-12
        # The quiet lead-in/out: the first and last 50 ms hold almost nothing.
        assert np.max(np.abs(arr[:50])) < 1e-3 * peak
        assert np.max(np.abs(arr[-50:])) < 1e-3 * peak


@pytest.mark.parametrize("key", CASES)
def test_a_v_x_mutually_consistent(refs: dict, key: str) -> None:
    _, ref = _get(refs, key)
    dx = np.gradient(ref.x_m, ref.dt_s)
    dv = np.gradient(ref.v_m_s, ref.dt_s)
    assert np.max(np.abs(dx - ref.v_m_s)) < 1e-3 * ref.pgv_m_s
    assert np.max(np.abs(dv - ref.a_m_s2)) < 5e-3 * ref.pga_m_s2


@pytest.mark.parametrize("key", CASES)
def test_pga_preserved(refs: dict, key: str) -> None:
    gm, ref = _get(refs, key)
    # Against the raw record: the 25 Hz low-pass lowers the PGA of records rich in high
    # frequencies (Chi-Chi TCU045-N by 8 %), and band-limited reconstruction of 0.02 s records
    # finds peaks between the samples; docs/motions.md reports the spread over the 44.
    assert ref.pga_m_s2 == pytest.approx(gm.pga_m_s2, rel=0.10)


@pytest.mark.parametrize("key", ["kobe-jma", "chalfant", "kobe"])
def test_resampling_preserves_pga_pgv_pgd(refs: dict, key: str) -> None:
    gm, ref = _get(refs, key)
    same_rate = process(gm, rate_hz=1.0 / gm.dt_s)  # identical chain without resampling
    assert ref.pga_m_s2 == pytest.approx(same_rate.pga_m_s2, rel=0.03)
    assert ref.pgv_m_s == pytest.approx(same_rate.pgv_m_s, rel=0.01)
    assert ref.pgd_m == pytest.approx(same_rate.pgd_m, rel=0.01)


@pytest.mark.shared_records
def test_measured_peaks_of_shared_records(refs: dict) -> None:
    _, ref = _get(refs, "kobe-jma")
    assert ref.pga_m_s2 / G == pytest.approx(0.842, abs=0.01)
    assert ref.pgv_m_s == pytest.approx(0.907, abs=0.02)
    assert ref.pgd_m == pytest.approx(0.203, abs=0.01)


def test_sine_record_integrates_to_the_known_displacement() -> None:
    # a = A sin(2 pi f t) in the middle of a long quiet record: x amplitude A / (2 pi f)^2.
    dt, f, amp = 0.01, 1.0, 2.0
    t = np.arange(0.0, 40.0, dt)
    env = np.clip((t - 5.0) / 3.0, 0, 1) * np.clip((35.0 - t) / 3.0, 0, 1)
    env = 0.5 - 0.5 * np.cos(np.pi * env)
    gm = GroundMotion("sine", dt, amp * env * np.sin(2 * np.pi * f * t))
    ref = process(gm)
    mid = (ref.t_s > 15.0) & (ref.t_s < 25.0)
    w = 2 * np.pi * f
    # Amplitudes by least squares on sin/cos at f (a slow residual does not bias them).
    basis = np.column_stack(
        [np.sin(w * ref.t_s[mid]), np.cos(w * ref.t_s[mid]), np.ones(mid.sum()), ref.t_s[mid]]
    )
    for arr, expected in ((ref.x_m, amp / w**2), (ref.v_m_s, amp / w), (ref.a_m_s2, amp)):
        c = np.linalg.lstsq(basis, arr[mid], rcond=None)[0]
        assert np.hypot(c[0], c[1]) == pytest.approx(expected, rel=2e-3)
    # Record time 0 sits at reference time pad_s.
    pad = DEFAULTS["pad_s"]
    assert ref.metadata["record_start_in_reference_s"] == pytest.approx(pad)
    assert ref.duration_s == pytest.approx(gm.duration_s + 2 * pad, abs=2e-3)


def test_band_pass_removes_out_of_band_content() -> None:
    dt = 0.005
    t = np.arange(0.0, 60.0, dt)
    taper = np.sin(np.pi * t / t[-1]) ** 2
    in_band = np.sin(2 * np.pi * 2.0 * t)
    gm = GroundMotion("mix", dt, taper * (in_band + np.sin(2 * np.pi * 60.0 * t)))
    ref = process(gm)
    spec = np.abs(np.fft.rfft(ref.a_m_s2))
    freqs = np.fft.rfftfreq(ref.n, ref.dt_s)
    peak_2 = spec[np.argmin(np.abs(freqs - 2.0))]
    peak_60 = spec[np.argmin(np.abs(freqs - 60.0))]
    assert peak_60 < 1e-3 * peak_2


def test_crop_duration_ends_at_rest() -> None:
    gm = record("kobe")
    ref = process(gm, start_s=5.0, duration_s=10.0)
    assert ref.duration_s == pytest.approx(10.0 + 2 * DEFAULTS["pad_s"], abs=2e-3)
    assert ref.metadata["start_s"] == pytest.approx(5.0)
    assert abs(ref.x_m[-1]) < 1e-12 and abs(ref.v_m_s[-1]) < 1e-12
    assert np.max(np.abs(ref.x_m[-50:])) < 1e-3 * ref.pgd_m


def test_odd_time_step_uses_spline_and_stays_consistent() -> None:
    dt = 1 / 97.0  # not a rational ratio to 1 kHz with a small denominator
    t = np.arange(0.0, 20.0, dt)
    gm = GroundMotion("odd", dt, np.sin(np.pi * t / t[-1]) ** 2 * np.sin(2 * np.pi * 1.5 * t))
    ref = process(gm)
    assert ref.dt_s == pytest.approx(1e-3)
    assert ref.pga_m_s2 == pytest.approx(gm.pga_m_s2, rel=0.03)
    dv = np.gradient(ref.v_m_s, ref.dt_s)
    assert np.max(np.abs(dv - ref.a_m_s2)) < 5e-3 * ref.pga_m_s2


def test_all_zero_record_processes_to_zero() -> None:
    ref = process(GroundMotion("zero", 0.01, np.zeros(500)))
    assert ref.pga_m_s2 == 0.0 and ref.pgd_m == 0.0


@pytest.mark.parametrize(
    ("kwargs", "exc", "words"),
    [
        ({"rate_hz": 0.0}, ConfigError, "rate_hz"),
        ({"highpass_hz": -1.0}, ConfigError, "highpass_hz"),
        ({"highpass_hz": 30.0}, ConfigError, "lower highpass_hz"),
        ({"order": 0}, ConfigError, "order"),
        ({"duration_s": 0.0}, ConfigError, "duration_s"),
        ({"start_s": 1e3}, MotionError, "past the end"),
        ({"duration_s": 0.01}, MotionError, "give a longer duration"),
    ],
)
def test_bad_options(kwargs: dict, exc: type, words: str) -> None:
    gm = GroundMotion("s", 0.01, np.sin(np.arange(1000) * 0.1))
    with pytest.raises(exc, match=words):
        process(gm, **kwargs)


def test_reference_validates() -> None:
    t = np.arange(5) * 0.001
    z = np.zeros(5)
    with pytest.raises(MotionError, match="lengths differ"):
        Reference(t, z, z, np.zeros(4), 0.001)
    with pytest.raises(MotionError, match="uniform grid"):
        Reference(t * 2, z, z, z, 0.001)
    with pytest.raises(MotionError, match="finite"):
        Reference(t, z, z, np.array([0, 0, np.nan, 0, 0]), 0.001)
    ref = Reference(t, z, z, z, 0.001)
    with pytest.raises(ValueError):
        ref.x_m[0] = 1.0


def test_a_record_too_finely_sampled_to_process_is_refused_before_allocating(tmp_path,
                                                                            cli_in_process):
    # 2000 samples at dt = 1e-9 s: the filter's pad alone would be 1.2e11 samples (894 GiB);
    # refused by the one memory check, naming the time step, before any array is made.
    gm = GroundMotion("fine", 1e-9, 0.1 * G * np.sin(np.arange(2000) * 1e-3))
    with pytest.raises(MotionError, match=r"dt = 1e-09 s.*GiB, more than half the"):
        process(gm)
    csv = tmp_path / "fine.csv"
    csv.write_text("time_s,accel_g\n" + "".join(f"{k * 1e-9:.12g},{0.1 * np.sin(k * 1e-3):.6g}\n"
                                                for k in range(2000)))
    p = cli_in_process("run", "--motion", str(csv), "--out", str(tmp_path / "r"))
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("error: ") and "dt = 1e-09" in p.stderr
    assert not (tmp_path / "r").exists()


def test_a_record_without_motion_in_the_band_is_refused_not_scaled_by_1e13():
    # a constant 0.5 g: the detrend and the band-pass leave rounding noise only
    gm = GroundMotion("offset", 0.01, np.full(2000, 0.5 * G))
    with pytest.raises(MotionError, match=r"'offset': the band-pass .* keeps .* an offset"):
        process(gm)
