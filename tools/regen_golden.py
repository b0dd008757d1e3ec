"""Regenerate the golden runs (tests/data/golden_loop_v<N>.npz) after a deliberate change.

    python tools/regen_golden.py            # writes golden_loop_v<N+1>.npz, removes v<N>

tests/experiment/test_loop_split.py replays every stored run and compares its signals with the
file's. When that test fails because the loop's numbers changed on purpose (a law shared
between the twin and the filters rounds differently, a model was corrected), first measure how
far every run moved (``python tools/bit_identity.py``, docs/benchmarks.md "The golden runs"),
then regenerate here and commit the new file with the change that caused it. The file records
its version, the commit it was made from (``-dirty`` when the tree had uncommitted changes)
and, per run, the settings it was run with, so the test replays exactly what was recorded.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from types import SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"
# Three runs on the ideal twin, 4 s of Kobe from 8 s: PID without a filter, FSMC + AUKF with the
# test structure, SMC + EKF; the filter's load estimate fed forward (the paper's scheme).
CASES = [
    {"controller": "pid", "estimator": "none", "structure": False, "seed": 0},
    {"controller": "fsmc", "estimator": "aukf", "structure": True, "seed": 3},
    {"controller": "smc", "estimator": "ekf", "structure": False, "seed": 1},
]
COMMON = {"twin": "ideal", "load_feedback": "filter"}
RECORD = {"name": "kobe", "duration_s": 4.0, "start_s": 8.0}
SIGNALS = ("x_m", "v_m_s", "iq_a", "torque_cmd_n_m", "acc_meas_m_s2", "cam_x_m", "x_hat_m",
           "v_hat_m_s", "r_acc")


def case_key(case: dict) -> str:
    """The run's prefix in the file."""
    return f"{case['controller']}_{case['estimator']}_{int(case['structure'])}_{case['seed']}"


def stored_files(folder: Path = DATA) -> list[Path]:
    """The golden files in ``folder``, oldest version first."""
    return sorted(folder.glob("golden_loop_v*.npz"), key=lambda p: int(p.stem.rsplit("v", 1)[1]))


def replay(data: Mapping[str, np.ndarray], case: dict) -> dict[str, np.ndarray]:
    """Run ``case`` on the reference stored with it, with the file's settings; returns the
    recorded signals. tests/experiment/test_loop_split.py does the same and compares."""
    from shaketable.sim.config import load_config
    from shaketable.sim.runner import simulate

    x, v, a = data[f"{case_key(case)}/ref"]
    common = json.loads(str(data["meta/common"]))
    r = simulate(SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=a), load_config(), **common, **case)
    return {name: np.asarray(r[name]) for name in json.loads(str(data["meta/signals"]))}


def _commit() -> str:
    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        rev = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "src")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return rev + ("-dirty" if dirty else "")


def regenerate(folder: Path = DATA) -> Path:
    """Record every case from the current code into the next version's file."""
    from shaketable.sim.config import load_config
    from shaketable.sim.reference import prepare_reference

    old = stored_files(folder)
    version = int(old[-1].stem.rsplit("v", 1)[1]) + 1 if old else 1
    cfg = load_config()
    out: dict[str, np.ndarray] = {
        "meta/version": np.array(version), "meta/commit": np.array(_commit()),
        "meta/cases": np.array(json.dumps(CASES)), "meta/common": np.array(json.dumps(COMMON)),
        "meta/signals": np.array(json.dumps(SIGNALS)), "meta/record": np.array(json.dumps(RECORD)),
    }
    for case in CASES:
        prep = prepare_reference(RECORD["name"], cfg, structure=case["structure"],
                                 duration_s=RECORD["duration_s"], start_s=RECORD["start_s"])
        ref = prep.reference
        out[f"{case_key(case)}/ref"] = np.vstack([ref.x_m, ref.v_m_s, ref.a_m_s2])
    # Replayed from the stored reference, as the test does, so that the file is what it checks.
    for case in CASES:
        signals = replay(out, case)
        out.update({f"{case_key(case)}/{n}": s for n, s in signals.items()})
    path = folder / f"golden_loop_v{version}.npz"
    np.savez_compressed(path, **out)
    for p in old:
        p.unlink()
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 epilog="docs/benchmarks.md, 'The golden runs', says when and "
                                        "how to regenerate.")
    ap.add_argument("--folder", type=Path, default=DATA,
                    help="where the golden files are (default tests/data)")
    args = ap.parse_args(argv)
    path = regenerate(args.folder)
    print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
