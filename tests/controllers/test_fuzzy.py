"""The compiled Table 1 fuzzy system against scikit-fuzzy's ControlSystemSimulation."""

from __future__ import annotations

import numpy as np
import pytest

from shaketable.controllers.fuzzy import RULES, TERMS, fis_eval, infer, output_peak
from shaketable.errors import ConfigError

PEAKS = (-1.0, -0.5, 0.0, 0.5, 1.0)

# Table 1 transcribed independently of the module (rows: velocity error, columns: acceleration
# error), so that a typo in RULES fails here.
TABLE1 = [
    "nb nb nm nm ze",
    "nb nm nm ze pm",
    "nm nm ze pm pm",
    "nm ze pm pm pb",
    "ze pm pm pb pb",
]


def _skfuzzy_sim(resolution: int):
    # Imported here, not at collection: skfuzzy.control costs seconds in every worker.
    skfuzzy = pytest.importorskip("skfuzzy")
    ctrl = pytest.importorskip("skfuzzy.control")
    u = np.linspace(-1.0, 1.0, resolution)
    ev = ctrl.Antecedent(u, "ev")
    ea = ctrl.Antecedent(u, "ea")
    out = ctrl.Consequent(u, "u", defuzzify_method="centroid")
    for var in (ev, ea, out):
        for c, name in zip(PEAKS, TERMS, strict=True):
            var[name] = skfuzzy.trimf(u, [max(c - 0.5, -1.0), c, min(c + 0.5, 1.0)])
    rules = [
        ctrl.Rule(ev[TERMS[i]] & ea[TERMS[j]], out[cons])
        for i, row in enumerate(TABLE1)
        for j, cons in enumerate(row.split())
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))


def test_rule_table_is_table_1() -> None:
    for i, row in enumerate(TABLE1):
        assert [TERMS[c] for c in RULES[i]] == row.split()


# The input grid reaches beyond the universe (clipping) and puts points in every rule cell;
# the finest output universe, whose cost grows with it, gets a coarser grid (0.1 apart: still
# on every peak, five points a cell each way), as the 201 case covers the inputs densely.
@pytest.mark.parametrize(("resolution", "n_grid", "n_random"),
                         [(201, 51, 400), (1001, 23, 100), (13, 51, 400)])
@pytest.mark.slow
def test_matches_skfuzzy_on_grid(resolution: int, n_grid: int, n_random: int) -> None:
    g = np.linspace(-1.1, 1.1, n_grid)
    a, b = np.meshgrid(g, g, indexing="ij")
    rng = np.random.default_rng(3)
    extra = rng.uniform(-1.0, 1.0, (2, n_random))
    xv = np.concatenate([a.ravel(), extra[0]])
    xa = np.concatenate([b.ravel(), extra[1]])
    sim = _skfuzzy_sim(resolution)
    sim.input["ev"] = xv
    sim.input["ea"] = xa
    sim.compute()
    ref = np.asarray(sim.output["u"], dtype=float)
    ours = np.array([fis_eval(p, q, resolution) for p, q in zip(xv, xa, strict=True)])
    np.testing.assert_allclose(ours, ref, rtol=1e-6, atol=1e-12)
    # The outputs are not trivially equal: they span the range and vary.
    assert ours.min() < -0.8 and ours.max() > 0.8
    assert np.unique(ours.round(6)).size > xv.size // 6


def test_scalar_path_matches_skfuzzy() -> None:
    # skfuzzy's scalar compute() takes a different code path (find_memberships) than arrays.
    sim = _skfuzzy_sim(201)
    for p, q in [(0.13, -0.71), (0.62, 0.38), (-0.27, 0.27), (0.8, -0.05)]:
        sim.input["ev"] = p
        sim.input["ea"] = q
        sim.compute()
        assert infer(p, q) == pytest.approx(sim.output["u"], rel=1e-6, abs=1e-12)


@pytest.mark.slow
def test_each_rule_alone_gives_its_consequent() -> None:
    # At the input peaks (c_i, c_j) only rule (i, j) fires, with strength 1: the output is the
    # centroid of the whole consequent triangle. For nm, ze, pm that is its peak; for nb and pb
    # (half triangles at the universe ends) it is -1 + 1/6 and 1 - 1/6, which is still the
    # point of maximal membership of that term and of no other.
    sim = _skfuzzy_sim(201)
    for i, ci in enumerate(PEAKS):
        for j, cj in enumerate(PEAKS):
            cons = TABLE1[i].split()[j]
            k = TERMS.index(cons)
            y = infer(ci, cj)
            sim.input["ev"] = ci
            sim.input["ea"] = cj
            sim.compute()
            assert y == pytest.approx(sim.output["u"], rel=1e-9, abs=1e-12)
            expected = PEAKS[k] if 0 < k < 4 else np.sign(PEAKS[k]) * (1.0 - 1.0 / 6.0)
            assert y == pytest.approx(expected, abs=1e-9), (TERMS[i], TERMS[j], cons)
            memberships = [max(0.0, 1.0 - abs(y - c) / 0.5) for c in PEAKS]
            assert int(np.argmax(memberships)) == k


def test_nearly_monotone_odd_and_peak() -> None:
    g = np.linspace(-1, 1, 41)
    z = np.array([[infer(p, q) for q in g] for p in g])
    # Mamdani max-min + centroid is not exactly monotone: where pm and pb are both cut, the
    # centroid can step back by up to about 0.02 (e.g. x_v 0.70 -> 0.75 at x_a = 0.9).
    assert np.diff(z, axis=0).min() > -0.025 and np.diff(z, axis=1).min() > -0.025
    assert np.all(z[-1] - z[0] > 0.3) and np.all(z[:, -1] - z[:, 0] > 0.3)
    np.testing.assert_allclose(z, -z[::-1, ::-1], atol=1e-12)  # Table 1 is odd-symmetric
    assert output_peak() == pytest.approx(5.0 / 6.0, abs=1e-12)
    assert infer(0.0, 0.0) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("bad", [200, 4, 1.5, True])
def test_resolution_validated(bad) -> None:
    with pytest.raises(ConfigError):
        infer(0.1, 0.2, resolution=bad)
