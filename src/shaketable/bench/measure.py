"""In-process measurements: per-step medians of every kernel, the peers, the warm 40 s run.

Run as ``python -m shaketable.bench.measure [--quick]`` (the orchestrator does so, in a child
whose NUMBA_CACHE_DIR is the one the cold runs just filled, so that these figures never pay a
recompile of the loop because another engineer edited a file); prints one JSON object.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

MOTION = "kobe"
RUN_S = 40.0
CONFIGURATIONS: dict[str, tuple[str, str]] = {  # the paper's five: (controller, estimator)
    "pid+none": ("pid", "none"),  # "pid" alone is the controller step
    "fsmc+ekf": ("fsmc", "ekf"),
    "fsmc+ukf": ("fsmc", "ukf"),
    "fsmc+aekf": ("fsmc", "aekf"),
    "fsmc+aukf": ("fsmc", "aukf"),
}


@dataclass(frozen=True)
class Reps:
    """How much to repeat: ``batch`` steps per timed call, ``reps`` timed calls (median)."""

    batch: int
    reps: int
    peer_batch: int  # FilterPy steps per timed call
    peer_reps: int
    fuzzy_batch: int  # scikit-fuzzy inferences per timed call (~18 ms each)
    fuzzy_reps: int
    warm_runs: int


FULL = Reps(batch=2000, reps=31, peer_batch=100, peer_reps=15, fuzzy_batch=10, fuzzy_reps=11,
            warm_runs=3)
QUICK = Reps(batch=300, reps=5, peer_batch=10, peer_reps=3, fuzzy_batch=3, fuzzy_reps=3,
             warm_runs=1)


def median_step_us(batch_fn: Callable[[int, int], Any], batch: int, reps: int) -> float:
    """Median over ``reps`` timed batches of the per-step time, in microseconds.

    ``batch_fn(n, start)`` runs n steps from input row ``start``; one untimed call first
    compiles/loads the kernel and warms caches and branch predictors.
    """
    batch_fn(min(batch, 200), 0)
    times = []
    for r in range(reps):
        t0 = time.perf_counter()
        batch_fn(batch, (r + 1) * batch)
        times.append((time.perf_counter() - t0) / batch)
    return statistics.median(times) * 1e6


def _python_loop(step: Callable[[Any], Any], rows: np.ndarray) -> Callable[[int, int], None]:
    m = rows.shape[0]

    def run(n: int, start: int) -> None:
        for j in range(n):
            step(rows[(start + j) % m])

    return run


def measure(reps: Reps, log: Callable[[str], None] = lambda s: None) -> dict[str, Any]:
    """Everything measured in this process; keys as the ``shaketable bench --json`` object."""
    from shaketable.bench import kernels as kn
    from shaketable.bench import peers
    from shaketable.controllers.fuzzy import DEFAULT_RESOLUTION
    from shaketable.estimators.bundles import FilterArrays
    from shaketable.plants.table import N_PLANT_X
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference
    from shaketable.sim.runner import (
        CONTROL_DT_S,
        build_controller,
        build_estimator,
        simulate,
    )
    from shaketable.sim.timing import control_step_cost_us, recorded_inputs

    cfg = load_config()
    prep = prepare_reference(MOTION, cfg, duration_s=RUN_S)
    ref = prep.reference

    # Warm 40 s run: the first run loads (or compiles) the loop, the next ones are timed.
    log("40 s closed loop, FSMC + AUKF (first run loads the compiled loop)")
    first = simulate(ref, cfg, controller="fsmc", estimator="aukf")
    walls = []
    for _ in range(reps.warm_runs):
        t0 = time.perf_counter()
        simulate(ref, cfg, controller="fsmc", estimator="aukf")
        walls.append(time.perf_counter() - t0)
    out: dict[str, Any] = {
        "run_40s_warm_s": statistics.median(walls),
        "run_steps": int(first.meta["steps"]),
        "run_safety_stop": first.meta["safety_stop"],
    }

    s = first.signals
    step: dict[str, float] = {}

    # Plant: one control period of drive + RK4 sub-steps under the run's torque commands.
    log("plant step")
    plant = kn.DrivenPlant(cfg.table.pack(False, CONTROL_DT_S), np.zeros(N_PLANT_X),
                           np.zeros(2), np.zeros((5, N_PLANT_X)), np.zeros(2))
    torque = np.ascontiguousarray(s["torque_cmd_n_m"])
    step["plant"] = median_step_us(
        lambda n, k: kn.plant_loop(n, k, plant, torque, CONTROL_DT_S),
        reps.batch, reps.reps)

    # Estimators: the run's inputs, with all three channels present at every step (the
    # camera's value is the true position; its age 0), the most expensive update.
    rows = recorded_inputs(first)
    rows_all = rows.copy()
    rows_all[:, 7] = s["x_m"]
    rows_all[:, 10] = 1.0
    rows_all[:, 13] = 0.0
    ests: dict[str, Any] = {}
    for name in ("ekf", "ukf", "aekf", "aukf"):
        log(f"estimator step {name}")
        comp, obj = build_estimator(name, cfg)
        ests[name] = obj
        a = FilterArrays(*comp.arrays)
        step[name] = median_step_us(
            lambda n, k, kind=comp.kind, a=a: kn.estimator_loop(n, k, kind, a, rows_all),
            reps.batch, reps.reps)

    # Controllers: the run's reference and estimator feedback.
    crow = np.ascontiguousarray(np.column_stack([
        s["x_ref_m"], s["v_ref_m_s"], s["a_ref_m_s2"], s["x_hat_m"], s["v_hat_m_s"],
        s["a_hat_m_s2"], s["tload_hat_n_m"], np.ones_like(s["x_m"])]))
    for name in ("pid", "smc", "fsmc"):
        log(f"controller step {name}")
        c = build_controller(name, cfg)
        p, st = c.arrays
        step[name] = median_step_us(
            lambda n, k, kind=c.kind, p=p, st=st: kn.controller_loop(n, k, kind, p, st, crow,
                                                                     CONTROL_DT_S),
            reps.batch, reps.reps)

    # The fuzzy inference alone, on the normalised inputs the FSMC fed it in the run.
    fsmc = cfg.fsmc
    sv = (crow[:, 1] - crow[:, 4]) + fsmc.alpha_per_s * (crow[:, 0] - crow[:, 3])
    sd = (crow[:, 2] - crow[:, 5]) + fsmc.alpha_per_s * (crow[:, 1] - crow[:, 4])
    xs = np.ascontiguousarray(np.clip(np.column_stack(
        [sv / fsmc.s_scale_m_s, sd / fsmc.sdot_scale_m_s2]), -1.0, 1.0))
    log("fuzzy inference")
    step["fuzzy"] = median_step_us(
        lambda n, k: kn.fuzzy_loop(n, k, xs, DEFAULT_RESOLUTION), reps.batch, reps.reps)

    # Full control steps of the paper's configurations over the run's real inputs (camera
    # every 33 ms, with its latency), sim.timing's measurement.
    for key, (ctrl, est) in CONFIGURATIONS.items():
        log(f"control step {key}")
        step[key] = control_step_cost_us(ctrl, est, cfg, rows, batch=reps.batch,
                                         repeats=reps.reps)
    out["step_us"] = step

    # Peers, on the same rows (all channels present) and the same model; whichever of them
    # is installed is measured, the others are null.
    import warnings

    gone = peers.missing()
    have_fp = "filterpy" not in gone
    have_sk = "scikit-fuzzy" not in gone and "networkx" not in gone
    pu: dict[str, float | None] = dict.fromkeys(
        ("filterpy_ukf", "filterpy_ekf", "skfuzzy", "filterpy_ukf+skfuzzy"))
    out["notes"] = []
    if gone:
        out["notes"].append(
            f"peers not measured: {', '.join(gone)} not installed; "
            "install them with pip install 'shaketable[bench]'")
    with warnings.catch_warnings():  # skfuzzy/networkx deprecations are not ours to show
        warnings.simplefilter("ignore")
        if have_fp:
            log("peer: FilterPy UKF")
            pu["filterpy_ukf"] = median_step_us(
                _python_loop(peers.filterpy_ukf_step(ests["ukf"]), rows_all),
                reps.peer_batch, reps.peer_reps)
            log("peer: FilterPy EKF")
            pu["filterpy_ekf"] = median_step_us(
                _python_loop(peers.filterpy_ekf_step(ests["ekf"]), rows_all),
                reps.peer_batch, reps.peer_reps)
        if have_sk:
            log("peer: scikit-fuzzy")
            one = peers.skfuzzy_step(peers.skfuzzy_simulation(DEFAULT_RESOLUTION))
            pu["skfuzzy"] = median_step_us(
                _python_loop(lambda r: one(r[0], r[1]), xs), reps.fuzzy_batch, reps.fuzzy_reps)
        if have_fp and have_sk:
            log("peer: FilterPy UKF + scikit-fuzzy control step")
            _, est_new = build_estimator("ukf", cfg)
            pu["filterpy_ukf+skfuzzy"] = median_step_us(
                _python_loop(peers.peer_control_step(est_new, fsmc), rows_all),
                reps.fuzzy_batch, reps.fuzzy_reps)
    out["peers_us"] = pu
    return out


def main(argv: list[str] | None = None) -> None:
    args = sys.argv[1:] if argv is None else argv
    reps = QUICK if "--quick" in args else FULL
    verbose = "--verbose" in args

    def log(msg: str) -> None:
        if verbose:
            sys.stderr.write(f"bench: {msg}\n")
            sys.stderr.flush()

    res = measure(reps, log)
    # NaN/inf are not JSON; a non-finite figure would be a bug, so make it visible as null.
    for sect in ("step_us", "peers_us"):
        for k, v in res[sect].items():
            if v is not None and not math.isfinite(v):
                res[sect][k] = None
    sys.stdout.write(json.dumps(res) + "\n")


if __name__ == "__main__":
    main()
