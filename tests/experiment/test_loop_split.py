"""The loop reproduces the stored golden runs (tests/data/golden_loop_v<N>.npz), to the bit on
the machine they were recorded on and within rounding elsewhere.

When a deliberate change moves the numbers, state how far every run moved
(``python tools/bit_identity.py``), then regenerate with ``python tools/regen_golden.py``
(docs/benchmarks.md, "The golden runs")."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from shaketable.sim.config import load_config
from shaketable.sim.runner import simulate

DATA = Path(__file__).resolve().parents[1] / "data"
FILES = sorted(DATA.glob("golden_loop_v*.npz"))
REGENERATE = ("if the change is deliberate, measure its effect with `python tools/bit_identity.py`"
              " and regenerate with `python tools/regen_golden.py` (docs/benchmarks.md, "
              "\"The golden runs\")")


def _cases() -> list[dict]:
    if len(FILES) != 1:
        return []
    return json.loads(str(np.load(FILES[0])["meta/cases"]))


def test_one_versioned_golden_file_with_its_provenance():
    assert len(FILES) == 1, f"expected one golden_loop_v<N>.npz in {DATA}, found {FILES}"
    data = np.load(FILES[0])
    assert int(data["meta/version"]) == int(FILES[0].stem.rsplit("v", 1)[1])
    assert len(str(data["meta/commit"]).split("-")[0]) == 40
    assert _cases(), "the file records no runs"


@pytest.mark.parametrize("case", _cases(), ids=lambda c: "_".join(str(v) for v in c.values()))
def test_loop_reproduces_the_golden_run(case):
    data = np.load(FILES[0])
    key = f"{case['controller']}_{case['estimator']}_{int(case['structure'])}_{case['seed']}"
    x, v, a = data[f"{key}/ref"]
    r = simulate(SimpleNamespace(x_m=x, v_m_s=v, a_m_s2=a), load_config(),
                 **json.loads(str(data["meta/common"])), **case)
    for name in json.loads(str(data["meta/signals"])):
        want = data[f"{key}/{name}"]
        np.testing.assert_allclose(
            r[name], want, rtol=1e-9, atol=1e-12 * np.nanmax(np.abs(want)), equal_nan=True,
            err_msg=f"{name} of {key} no longer matches {FILES[0].name} (recorded at "
                    f"{data['meta/commit']}); {REGENERATE}")
