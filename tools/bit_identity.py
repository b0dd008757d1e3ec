"""Are two checkouts' runs the same to the bit? Save every signal of a set of runs, or compare.

    PYTHONPATH=A/src XDG_CACHE_HOME=/tmp/a python tools/bit_identity.py save a.npz
    PYTHONPATH=B/src XDG_CACHE_HOME=/tmp/b python tools/bit_identity.py save b.npz
    python tools/bit_identity.py compare a.npz b.npz

The runs: 3 s of Kobe from 8 s, seed 2, on both twins, every estimator family and controller,
one with injected faults; two with the disturbance observer as the load feedback, one with the
filter's load estimate, two with the reversal compensation on (``[reversal]`` as in
docs/control.md's study). ``compare`` prints, per run, "bit-identical" or the signals that
differ with their largest absolute difference.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

CASES = [("pid", "none", "ideal", ()), ("fsmc", "aukf", "ideal", ()),
         ("smc", "ekf", "ideal", ()), ("tvc", "ukf", "ideal", ()),
         ("smc-sign", "sage-husa", "ideal", ()), ("pid", "aekf-paper", "ideal", ()),
         ("fsmc", "aukf", "realistic", ()),
         ("fsmc", "aekf", "realistic",
          ("freeze:linear_encoder@1", "spikes:accelerometer@0.5=20"))]
# Options beyond the first eight: (controller, estimator, twin, load feedback, reversal on).
OPTION_CASES = [("smc", "ekf", "realistic", "dob", False), ("fsmc", "aukf", "ideal", "dob", True),
                ("pid", "none", "realistic", None, True),
                ("fsmc", "aukf", "realistic", "filter", False)]


def save(out: str) -> None:
    from shaketable.sim.config import load_config
    from shaketable.sim.faults import parse_fault
    from shaketable.sim.reference import prepare_reference
    from shaketable.sim.runner import simulate

    cfg = load_config()
    ref = prepare_reference("kobe", cfg, structure=False, duration_s=3.0, start_s=8.0).reference
    res = {}
    for ctrl, est, twin, faults in CASES:
        r = simulate(ref, cfg, controller=ctrl, estimator=est, twin=twin, seed=2,
                     faults=[parse_fault(f) for f in faults])
        key = f"{ctrl}_{est}_{twin}_{'+'.join(faults)}"
        res.update({f"{key}/{name}": np.asarray(v) for name, v in r.signals.items()})
    rev_cfg = replace(cfg, reversal=replace(cfg.reversal, coulomb_n_m=0.092, pulse_n_m=0.092,
                                            pulse_time_s=0.005))
    for ctrl, est, twin, load_feedback, reversal in OPTION_CASES:
        r = simulate(ref, rev_cfg if reversal else cfg, controller=ctrl, estimator=est, twin=twin,
                     seed=2, load_feedback=load_feedback)
        key = f"{ctrl}_{est}_{twin}_lf-{load_feedback or 'config'}{'_reversal' if reversal else ''}"
        res.update({f"{key}/{name}": np.asarray(v) for name, v in r.signals.items()})
    np.savez(out, **res)


def compare(a_path: str, b_path: str) -> None:
    a, b = np.load(a_path), np.load(b_path)
    if set(a.files) != set(b.files):
        print("different signals:", sorted(set(a.files) ^ set(b.files)))
    for case in sorted({k.split("/")[0] for k in a.files}):
        diff = []
        for k in (k for k in a.files if k.startswith(case + "/") and k in b.files):
            x, y = a[k], b[k]
            if x.shape != y.shape:
                diff.append(f"{k.split('/')[1]} (shape)")
            elif not np.array_equal(x, y, equal_nan=True):
                diff.append(f"{k.split('/')[1]} ({np.nanmax(np.abs(x - y)):.3g})")
        print(f"{case}: {'bit-identical' if not diff else 'differs in ' + ', '.join(diff)}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["save"]:
        save(sys.argv[2])
    elif sys.argv[1:2] == ["compare"]:
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit("usage: bit_identity.py save OUT.npz | compare A.npz B.npz")
