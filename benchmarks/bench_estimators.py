"""Per-step cost of the estimator kernels against FilterPy on the same model.

    python benchmarks/bench_estimators.py [--steps 2000] [--reps 15]

Ours: estimate_step called from a compiled loop (as the runner does), median over ``reps``
blocks of ``steps`` steps, after warm-up; the figure is one predict + update with all three
channels present. Also the cost of one call from Python (``EstimatorKernel.step``), which
includes the interpreter-to-Numba call overhead. FilterPy: UnscentedKalmanFilter and
ExtendedKalmanFilter (predict + update, Python), the same RK4 model, Q and R.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

try:
    import shaketable  # noqa: F401
except ImportError:  # source checkout
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from shaketable.estimators import (
    EstimatorModelParams,
    default_q,
    default_r,
    estimate_step,
    make_estimator,
)
from shaketable.estimators.bundles import FilterArrays, Measurement
from shaketable.estimators.model import measure, measure_jacobian, rk4_step, rk4_step_jacobian


@njit(cache=True)
def _loop(kind, p, x, P, Q, R, aux, n):
    u = np.array([0.5, 30.0, 1.0])
    y = np.zeros(3)
    meas = Measurement(y, np.ones(3), np.zeros(3))
    f = FilterArrays(p, x, P, Q, R, aux)
    fb = np.zeros(5)
    for k in range(n):
        y[0] = 1e-6 * (k % 7)
        y[1] = 1e-5 * (k % 3)
        y[2] = 0.01 * ((k % 5) - 2)
        estimate_step(kind, f, u, meas, fb)
    return fb[0]


def bench_ours(name: str, steps: int, reps: int) -> tuple[float, float]:
    model = EstimatorModelParams.default()
    est = make_estimator(name, model, default_q(), default_r())
    _loop(est.kind, *est.arrays(), 10)
    ts = []
    for _ in range(reps):
        est = make_estimator(name, model, default_q(), default_r())
        t0 = time.perf_counter()
        _loop(est.kind, *est.arrays(), steps)
        ts.append((time.perf_counter() - t0) / steps)
    est = make_estimator(name, model, default_q(), default_r())
    u, y, m, a = np.array([0.5, 30.0, 1.0]), np.zeros(3), np.ones(3), np.zeros(3)
    est.step(u, y, m, a)
    tp = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(200):
            est.step(u, y, m, a)
        tp.append((time.perf_counter() - t0) / 200)
    return float(np.median(ts)), float(np.median(tp))


def bench_filterpy(kind: str, steps: int, reps: int) -> float:
    from filterpy.kalman import ExtendedKalmanFilter, MerweScaledSigmaPoints, UnscentedKalmanFilter

    model = EstimatorModelParams.default()
    est = make_estimator("ukf", model, default_q(), default_r())
    p = est.p
    u = np.array([0.5, 30.0, 1.0])

    def fx(x, dt):
        out = np.empty(5)
        rk4_step(p, np.ascontiguousarray(x, dtype=float), u, out)
        return out

    def hx(x):
        out = np.empty(3)
        measure(p, np.ascontiguousarray(x, dtype=float).reshape(-1), out)
        return out

    def hjac(x):
        H = np.empty((3, 5))
        measure_jacobian(p, np.ascontiguousarray(x, dtype=float).reshape(-1), H)
        return H

    z = np.zeros(3)
    if kind == "ukf":
        f = UnscentedKalmanFilter(5, 3, model.dt_s, hx, fx,
                                  MerweScaledSigmaPoints(5, 1.0, 2.0, 0.0))
        f.x, f.P, f.Q, f.R = est.x.copy(), est.P.copy(), np.diag(default_q()), np.diag(
            default_r())

        def one():
            f.predict()
            f.update(z)
    else:
        f = ExtendedKalmanFilter(5, 3)
        f.x, f.P, f.Q, f.R = est.x.copy()[:, None], est.P.copy(), np.diag(default_q()), np.diag(
            default_r())
        F = np.empty((5, 5))
        out = np.empty(5)

        def one():
            rk4_step_jacobian(p, f.x.reshape(-1).copy(), u, out, F)
            f.F = F
            f.x = out.copy()[:, None]  # nonlinear state prediction
            f.P = F @ f.P @ F.T + f.Q
            f.update(z[:, None], hjac, lambda x: hx(x)[:, None])

    one()
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        for _ in range(steps // 10):
            one()
        ts.append((time.perf_counter() - t0) / (steps // 10))
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=15)
    args = ap.parse_args()
    print(f"{'estimator':<22}{'us/step (compiled loop)':>26}{'us/step (Python call)':>24}")
    for name in ("ekf", "ukf", "aekf", "aukf"):
        loop_s, call_s = bench_ours(name, args.steps, args.reps)
        print(f"{'shaketable ' + name:<22}{loop_s * 1e6:>26.2f}{call_s * 1e6:>24.2f}")
    for kind in ("ekf", "ukf"):
        s = bench_filterpy(kind, args.steps, args.reps)
        print(f"{'filterpy ' + kind:<22}{'':>26}{s * 1e6:>24.1f}")


if __name__ == "__main__":
    main()
