"""Per-step cost of the supervisory controllers and of the fuzzy inference (compiled).

Run: ``PYTHONPATH=src python benchmarks/bench_controllers.py`` (numbers in docs/control.md).
Each figure is the median over 15 repetitions of a compiled loop of 20,000 calls, after a
warm-up, divided per call; inputs vary so no branch is constant. scikit-fuzzy's
ControlSystemSimulation (scalar inputs, the way a 1 kHz loop would call it) is timed beside.
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

from shaketable.controllers.dispatch import control_step
from shaketable.controllers.factory import make_controller
from shaketable.controllers.fuzzy import RULES, TERMS, fis_eval

N_CALLS = 20000
REPS = 15


@njit(cache=True)
def _loop_fis(xs: np.ndarray, resolution: int) -> float:
    acc = 0.0
    for i in range(xs.shape[0]):
        acc += fis_eval(xs[i, 0], xs[i, 1], resolution)
    return acc


@njit(cache=True)
def _loop_ctrl(kind: int, p: np.ndarray, s: np.ndarray, refs: np.ndarray,
               fbs: np.ndarray) -> float:
    acc = 0.0
    for i in range(refs.shape[0]):
        acc += control_step(kind, p, s, refs[i], fbs[i], 1e-3)
    return acc


def _median_ns(fn, *args) -> float:
    fn(*args)  # warm-up (compiles or loads the cache)
    ts = []
    for _ in range(REPS):
        t0 = time.perf_counter()
        fn(*args)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) / N_CALLS * 1e9


def _skfuzzy_us(resolution: int, n: int = 200) -> float:
    import skfuzzy
    from skfuzzy import control as ctrl

    u = np.linspace(-1.0, 1.0, resolution)
    ev, ea = ctrl.Antecedent(u, "ev"), ctrl.Antecedent(u, "ea")
    out = ctrl.Consequent(u, "u", defuzzify_method="centroid")
    for var in (ev, ea, out):
        for k, name in enumerate(TERMS):
            c = -1.0 + 0.5 * k
            var[name] = skfuzzy.trimf(u, [max(c - 0.5, -1.0), c, min(c + 0.5, 1.0)])
    rules = [ctrl.Rule(ev[TERMS[i]] & ea[TERMS[j]], out[TERMS[RULES[i, j]]])
             for i in range(5) for j in range(5)]
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)
    xs = np.random.default_rng(1).uniform(-1, 1, (n, 2))
    ts = []
    for a, b in xs:
        t0 = time.perf_counter()
        sim.input["ev"] = float(a)
        sim.input["ea"] = float(b)
        sim.compute()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    xs = rng.uniform(-1.2, 1.2, (N_CALLS, 2))
    refs = np.column_stack([rng.uniform(-0.07, 0.07, N_CALLS), rng.uniform(-0.1, 0.1, N_CALLS),
                            rng.uniform(-19.6, 19.6, N_CALLS)])
    fbs = np.column_stack([refs[:, 0] + rng.normal(0, 1e-4, N_CALLS),
                           refs[:, 1] + rng.normal(0, 5e-3, N_CALLS),
                           refs[:, 2] + rng.normal(0, 1.0, N_CALLS),
                           rng.normal(0, 0.05, N_CALLS), np.ones(N_CALLS)])
    print(f"median per call over {REPS} x {N_CALLS} compiled calls")
    for res in (201, 1001):
        ns = _median_ns(_loop_fis, xs, res)
        sk = _skfuzzy_us(res)
        print(f"  fuzzy inference (resolution {res:4d}): {ns / 1000:6.3f} us   "
              f"scikit-fuzzy ControlSystemSimulation: {sk:8.1f} us  ({sk * 1000 / ns:,.0f}x)")
    base = None
    for name in ("pid", "smc", "smc-sign", "fsmc"):
        kind, p, s0, _ = make_controller(name)
        ns = _median_ns(_loop_ctrl, kind, p, s0.copy(), refs, fbs)
        base = base or ns
        print(f"  control_step {name:8s}: {ns / 1000:6.3f} us  ({ns / base:4.1f}x PID)")


if __name__ == "__main__":
    main()
