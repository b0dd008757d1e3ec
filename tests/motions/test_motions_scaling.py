"""Scaling: never exceeds a limit, binds the right one, fails clearly when nothing fits."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from shaketable.errors import ConfigError, LimitError
from shaketable.motions import load
from shaketable.motions.processing import Reference, process
from shaketable.motions.scaling import (
    Envelope,
    apply,
    check,
    compress_time,
    default_envelope,
    fit_scale,
    peaks,
)
from shaketable.units import G

SHARED = Path(__file__).parents[2] / ".." / "shared" / "motions"


def rigid_current_model(
    mass_kg: float, amps_per_newton: float, coulomb_n: float, viscous_n_s_m: float
):
    """Drive current of a rigid table with smoothed Coulomb and viscous friction."""

    def model(a: np.ndarray, v: np.ndarray) -> np.ndarray:
        force = mass_kg * a + viscous_n_s_m * v + coulomb_n * np.tanh(v / 1e-3)
        return amps_per_newton * force

    return model


def sine_reference(amp_m: float, freq_hz: float, seconds: float = 10.0) -> Reference:
    t = np.arange(0.0, seconds, 1e-3)
    w = 2 * np.pi * freq_hz
    return Reference(
        t,
        amp_m * np.sin(w * t),
        amp_m * w * np.cos(w * t),
        -amp_m * w**2 * np.sin(w * t),
        1e-3,
        name=f"sine {freq_hz} Hz",
    )


@pytest.fixture(scope="module")
def refs() -> list[Reference]:
    out = [process(load(n)) for n in ("kobe", "northridge-mul009", "landers-yer270")]
    for name in ("RSN1106_KOBE_KJM000.AT2", "RSN558_CHALFANT.A_A-ZAK270.AT2"):
        if (SHARED / name).is_file():
            out.append(process(load(SHARED / name)))
    return out


def test_default_envelope_is_the_table_toml() -> None:
    env = default_envelope()
    assert env.stroke_m == 0.090
    assert env.max_velocity_m_s == 0.100
    assert env.max_acceleration_m_s2 == pytest.approx(2 * G)
    assert env.max_current_a == 10.0
    assert env.current_model is None
    assert env.limits() == {
        "stroke": pytest.approx(0.072),
        "velocity": 0.1,
        "acceleration": pytest.approx(2 * G),
    }


def test_never_exceeds_a_limit_random_envelopes(refs: list[Reference]) -> None:
    rng = np.random.default_rng(12345)
    bindings = set()
    for ref in refs:
        for _ in range(8):
            env = Envelope(
                stroke_m=rng.uniform(0.01, 0.5),
                stroke_margin=rng.uniform(0.5, 1.0),
                max_velocity_m_s=rng.uniform(0.02, 2.0),
                max_acceleration_m_s2=rng.uniform(0.5, 30.0),
                max_current_a=rng.uniform(2.0, 20.0),
                current_model=rigid_current_model(
                    rng.uniform(20, 200),
                    rng.uniform(0.001, 0.02),
                    rng.uniform(0, 50),
                    rng.uniform(0, 100),
                ),
            )
            fit = fit_scale(ref, env)
            bindings.add(fit.binding_limit)
            scaled = apply(ref, fit.factor)
            actual = peaks(scaled, env)
            for key, lim in env.limits().items():
                assert actual[key] <= lim, (ref.name, key)
            check(ref, env, fit.factor)  # and the checker agrees
            # The largest such factor: the binding limit is reached (to the bisection's 1e-6)
            # and 0.1 % more breaks it.
            assert actual[fit.binding_limit] == pytest.approx(
                env.limits()[fit.binding_limit], rel=2e-6
            )
            with pytest.raises(LimitError, match=fit.binding_limit):
                check(ref, env, fit.factor * 1.001)
    assert len(bindings) >= 3  # the random envelopes exercised several limits


@pytest.mark.parametrize(
    ("freq_hz", "binding"),
    # 10 mm sine: v = A w, a = A w^2 against 72 mm usable stroke, 0.1 m/s, 2 g.
    # stroke binds while A w < 0.1 * A / 0.072, i.e. f < 0.221 Hz; acceleration above
    # f = 19.6133 / 0.1 / (2 pi) = 31.2 Hz.
    [
        (0.05, "stroke"),
        (0.2, "stroke"),
        (0.25, "velocity"),
        (5.0, "velocity"),
        (30.0, "velocity"),
        (33.0, "acceleration"),
        (50.0, "acceleration"),
    ],
)
def test_binding_limit_on_sines(freq_hz: float, binding: str) -> None:
    amp = 0.01
    ref = sine_reference(amp, freq_hz, seconds=max(10.0, 2 / freq_hz))
    fit = fit_scale(ref, default_envelope())
    w = 2 * np.pi * freq_hz
    expected = min(0.072 / amp, 0.1 / (amp * w), 2 * G / (amp * w**2))
    assert fit.binding_limit == binding
    assert fit.factor == pytest.approx(expected, rel=1e-4)  # sampled peaks vs true peaks


def test_current_binds_and_bisection_is_tight() -> None:
    ref = sine_reference(0.01, 2.0)
    model = rigid_current_model(
        mass_kg=500.0, amps_per_newton=0.01, coulomb_n=30.0, viscous_n_s_m=50.0
    )
    env = Envelope(max_current_a=3.0, current_model=model)
    fit = fit_scale(ref, env)
    assert fit.binding_limit == "current"
    kin = min(0.072 / ref.pgd_m, 0.1 / ref.pgv_m_s, 2 * G / ref.pga_m_s2)
    assert fit.factor < kin
    assert fit.peaks["current"] <= 3.0
    assert (
        np.max(np.abs(model(1.0001 * fit.factor * ref.a_m_s2, 1.0001 * fit.factor * ref.v_m_s)))
        > 3.0
    )
    assert fit.utilisation()["current"] == pytest.approx(1.0, rel=1e-5)


def test_motionless_reference_cannot_fit() -> None:
    z = np.zeros(1000)
    ref = Reference(np.arange(1000) * 1e-3, z, z, z, 1e-3, name="still")
    with pytest.raises(LimitError, match="no motion"):
        fit_scale(ref, default_envelope())


def test_friction_alone_exceeds_the_current_limit() -> None:
    model = rigid_current_model(
        mass_kg=50.0, amps_per_newton=0.5, coulomb_n=30.0, viscous_n_s_m=0.0
    )  # 15 A of Coulomb friction alone
    env = Envelope(max_current_a=10.0, current_model=model)
    with pytest.raises(LimitError) as exc:
        fit_scale(sine_reference(0.01, 1.0), env)
    msg = str(exc.value)
    assert "friction alone needs 15 A" in msg and "limit 10 A" in msg
    assert "raise max_current_a" in msg


def test_current_model_that_never_fits() -> None:
    # Friction is fine, but the model demands 20 A whenever anything moves at all.
    def model(a: np.ndarray, v: np.ndarray) -> np.ndarray:
        return np.where(np.abs(a) > 0, 20.0, 0.0) * np.ones_like(a)

    env = Envelope(max_current_a=10.0, current_model=model)
    with pytest.raises(LimitError, match="at every scale"):
        fit_scale(sine_reference(0.01, 1.0), env)


def test_check_message_names_limit_value_and_fix() -> None:
    ref = process(load("kobe"))
    env = default_envelope()
    with pytest.raises(LimitError) as exc:
        check(ref, env, 1.0)
    msg = str(exc.value)
    assert "velocity" in msg
    assert f"{ref.pgv_m_s:.4g} m/s" in msg
    assert "limit 0.1 m/s" in msg
    assert "use a smaller --scale" in msg and "omit it" in msg
    assert "\n" not in msg
    with pytest.raises(ConfigError, match="scale factor"):
        check(ref, env, -1.0)


def test_a_scale_far_beyond_the_kinematic_limits_blames_the_scale_not_the_current_model(
        recwarn) -> None:
    # 1e308 overflows the current model's inertia term; the velocity limit is the one to name
    model = rigid_current_model(
        mass_kg=500.0, amps_per_newton=0.01, coulomb_n=30.0, viscous_n_s_m=50.0
    )
    env = Envelope(max_current_a=10.0, current_model=model)
    with pytest.raises(LimitError) as exc:
        check(sine_reference(0.01, 2.0), env, 1e308)
    msg = str(exc.value)
    assert "scale 1e+308" in msg and "above the table's" in msg and "model" not in msg
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_apply_scales_all_three_and_records_it() -> None:
    ref = sine_reference(0.01, 1.0)
    half = apply(apply(ref, 0.5), 0.5)
    np.testing.assert_allclose(half.x_m, 0.25 * ref.x_m)
    np.testing.assert_allclose(half.v_m_s, 0.25 * ref.v_m_s)
    np.testing.assert_allclose(half.a_m_s2, 0.25 * ref.a_m_s2)
    assert half.metadata["scale_factor"] == pytest.approx(0.25)


def test_compress_time_similitude() -> None:
    ref = process(load("kobe"))
    fast = compress_time(ref, 2.0)
    assert fast.dt_s == ref.dt_s
    assert fast.duration_s == pytest.approx(ref.duration_s / 2, abs=1e-3)
    assert fast.pgd_m == pytest.approx(ref.pgd_m, rel=1e-3)
    assert fast.pgv_m_s == pytest.approx(2 * ref.pgv_m_s, rel=1e-3)
    assert fast.pga_m_s2 == pytest.approx(4 * ref.pga_m_s2, rel=2e-2)
    dv = np.gradient(fast.v_m_s, fast.dt_s)
    assert np.max(np.abs(dv - fast.a_m_s2)) < 2e-2 * fast.pga_m_s2
    assert fast.metadata["time_scale"] == 2.0
    both = apply(ref, 0.5, time_scale=2.0)
    assert both.pgv_m_s == pytest.approx(ref.pgv_m_s, rel=1e-3)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"stroke_m": -0.09},
        {"stroke_margin": 1.5},
        {"stroke_margin": 0.0},
        {"max_velocity_m_s": 0.0},
        {"max_acceleration_m_s2": math.inf},
        {"max_current_a": -1.0},
        {"current_model": 3.0},
    ],
)
def test_envelope_validates(kwargs: dict) -> None:
    with pytest.raises(ConfigError):
        Envelope(**kwargs)
