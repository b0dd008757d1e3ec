"""Tune the process noise Q once, on records outside the comparison, for every filter alike.

    python tools/tune_q.py [--records northridge-mul009,loma-prieta-g03000,hector-mine-hec000]
        [--estimators ekf,ukf,aekf,aukf,sage-husa,vb-akf] [--scales=-3:1:0.5] [--duration 30]
        [--seeds 1] [--json FILE]

The procedure (docs/estimation.md, "Tuning Q"):

1. One free number: a scale s of the model's Q, q0 = s x default_q() (estimators/factory.py),
   the same shape for every filter; R starts as in the comparison (data/scenario.toml
   [filters] r0_factor x the sensors' true variances).
2. Records: three built-in FEMA P695 far-field components from events that are not in the
   comparison (data/scenario.toml compares Kobe 1995 JMA, with Kobe Nishi-Akashi as fallback,
   and Chalfant Valley 1986): Northridge 1994 Mulholland, Loma Prieta 1989 Gilroy #3, Hector
   Mine 1999. Realistic twin, bare table, FSMC (the comparison's controller for every filter),
   scaled to the table as `compare` does.
3. Cost of a filter at s: the mean over records and seeds of
   ln(estimate RMSE of displacement) + ln(estimate RMSE of velocity), estimate against the
   twin's truth (velocity is what the fusion exists for; the log makes the two units count
   alike). A run stopped by a limit switch costs +inf.
4. Grid on log10 s (default -3 .. 1 in half decades). Each filter's own best s is reported;
   the value chosen for all filters alike is the s that minimises the summed regret
   sum_f (J_f(s) - min J_f) over the filters, so that no filter is tuned for and none is
   sacrificed.

Prints a table (one row per scale, one column per filter) and the choice; --json writes
everything. The chosen value and this command are recorded in data/scenario.toml [q_tuning].
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from shaketable.errors import ConfigError
from shaketable.output.summary import estimation_metrics
from shaketable.sim.config import load_config
from shaketable.sim.reference import prepare_reference
from shaketable.sim.runner import ESTIMATORS, simulate
from shaketable.studies.scenarios import load_scenario

RECORDS = ("northridge-mul009", "loma-prieta-g03000", "hector-mine-hec000")
FILTERS = ("ekf", "ukf", "aekf", "aukf", "sage-husa", "vb-akf")


def _scales(text: str) -> np.ndarray:
    try:
        a, b, step = (float(v) for v in text.split(":"))
    except ValueError:
        raise ConfigError(f"--scales {text!r}: expected LO:HI:STEP in log10, e.g. -3:1:0.5"
                          ) from None
    if not (step > 0 and b >= a):
        raise ConfigError(f"--scales {text!r}: expected HI >= LO and STEP > 0")
    return np.round(np.arange(a, b + step / 2, step), 6)


def run_cost(prep: Any, cfg: Any, estimator: str, q_scale: float, r0_factor: float,
             seed: int) -> dict[str, float]:
    """One tuning run: the estimate's RMSE (mm, mm/s) and its cost term (inf if stopped)."""
    r = simulate(prep.reference, cfg, controller="fsmc", estimator=estimator, seed=seed,
                 estimator_init={"r0_factor": r0_factor, "q0_factor": q_scale})
    m = estimation_metrics(r)
    x, v = m["est_rmse_displacement_mm"], m["est_rmse_velocity_mm_s"]
    stopped = bool(r.meta.get("safety_stop"))
    ok = not stopped and math.isfinite(x) and math.isfinite(v) and x > 0 and v > 0
    return {"x_mm": x, "v_mm_s": v, "stopped": stopped,
            "cost": math.log(x) + math.log(v) if ok else math.inf}


def choose(costs: dict[str, np.ndarray], log_scales: np.ndarray) -> dict[str, Any]:
    """Each filter's best log10 s and the common s of least summed regret."""
    best = {f: float(log_scales[int(np.argmin(c))]) for f, c in costs.items()}
    regret = np.zeros(log_scales.size)
    for c in costs.values():
        regret += c - np.min(c)
    i = int(np.argmin(regret))
    return {"best_log10_scale": best, "regret": regret.tolist(),
            "chosen_log10_scale": float(log_scales[i]), "chosen_scale": 10.0 ** log_scales[i]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", default=",".join(RECORDS))
    ap.add_argument("--estimators", default=",".join(FILTERS))
    ap.add_argument("--scales", default="-3:1:0.5", help="log10 grid LO:HI:STEP")
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    try:
        log_scales = _scales(args.scales)
        filters = [f.strip() for f in args.estimators.split(",") if f.strip()]
        for f in filters:
            if f not in ESTIMATORS or f == "none":
                raise ConfigError(f"--estimators: {f!r} is not a filter; expected some of "
                                  f"{', '.join(e for e in ESTIMATORS if e != 'none')}")
        if args.seeds < 1:
            raise ConfigError(f"--seeds {args.seeds}: expected >= 1")
        records = [r.strip() for r in args.records.split(",") if r.strip()]
        sc = load_scenario()
        compared = {s.fallback for s in sc.records} | {s.key for s in sc.records}
        clash = [r for r in records if any(r.startswith(c) for c in compared if c)]
        if clash:
            raise ConfigError(f"--records {', '.join(clash)}: in the comparison "
                              "(data/scenario.toml); tune on other records")
        cfg = load_config()
        preps = {r: prepare_reference(r, cfg, duration_s=args.duration) for r in records}
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    r0_factor = sc.r0_factor
    runs: list[dict[str, Any]] = []
    costs = {f: np.zeros(log_scales.size) for f in filters}
    t0 = time.perf_counter()
    for f in filters:
        for i, ls in enumerate(log_scales):
            terms = []
            for rec, prep in preps.items():
                for seed in range(args.seeds):
                    out = run_cost(prep, cfg, f, 10.0 ** ls, r0_factor, seed)
                    runs.append({"estimator": f, "log10_scale": float(ls), "record": rec,
                                 "seed": seed, **out})
                    terms.append(out["cost"])
            costs[f][i] = float(np.mean(terms))
            print(f"{f:10s} log10 s = {ls:5.2f}  cost {costs[f][i]:8.3f}  "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    res = choose(costs, log_scales)
    print("log10 s  " + "  ".join(f"{f:>10s}" for f in filters) + "      regret")
    for i, ls in enumerate(log_scales):
        print(f"{ls:7.2f}  " + "  ".join(f"{costs[f][i]:10.3f}" for f in filters)
              + f"  {res['regret'][i]:10.3f}")
    print("best log10 s per filter: " + ", ".join(f"{f} {v:g}"
                                                  for f, v in res["best_log10_scale"].items()))
    print(f"chosen for every filter: q0_factor = {res['chosen_scale']:.4g} "
          f"(log10 {res['chosen_log10_scale']:g}); {len(runs)} runs, "
          f"{time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"command": " ".join(["python tools/tune_q.py", *(argv or sys.argv[1:])]),
                       "records": records, "r0_factor": r0_factor, "duration_s": args.duration,
                       "seeds": args.seeds, "log10_scales": log_scales.tolist(),
                       "costs": {f: c.tolist() for f, c in costs.items()}, **res,
                       "runs": runs}, fh, indent=1, default=float)
    return 0


if __name__ == "__main__":
    sys.exit(main())
