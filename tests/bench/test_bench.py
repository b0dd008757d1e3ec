"""Smoke test of ``shaketable bench --quick --json``: the object's shape, never its timings."""

from __future__ import annotations

import importlib.util
import json
import math

import pytest

STEP_KEYS = ("plant", "ekf", "ukf", "aekf", "aukf", "pid", "smc", "fsmc", "fuzzy",
             "pid+none", "fsmc+ekf", "fsmc+ukf", "fsmc+aekf", "fsmc+aukf")
PEER_KEYS = ("filterpy_ukf", "filterpy_ekf", "skfuzzy", "filterpy_ukf+skfuzzy")
RUN_KEYS = ("run_40s_cold_s", "run_40s_cold_nocache_s", "run_40s_warm_s")
MACHINE_KEYS = ("cpu", "cores", "python", "numpy", "numba", "scipy", "filterpy", "skfuzzy")


def _positive(v: object) -> bool:
    return isinstance(v, int | float) and math.isfinite(v) and v > 0


@pytest.mark.slow
def test_bench_quick_json(cli_in_process) -> None:
    # In this process: the bench's own children (the cold run, the measurements) are
    # fresh interpreters anyway; a third one for the command line would only add imports.
    proc = cli_in_process("bench", "--quick", "--json")
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stdout  # exactly one JSON object
    res = json.loads(lines[0])

    for k in STEP_KEYS:
        assert _positive(res["step_us"][k]), (k, res["step_us"].get(k))
    fp = importlib.util.find_spec("filterpy") is not None
    sk = all(importlib.util.find_spec(m) for m in ("skfuzzy", "networkx"))
    # Each peer is measured when its library is installed, else null (the bench extra).
    expected = {"filterpy_ukf": fp, "filterpy_ekf": fp, "skfuzzy": sk,
                "filterpy_ukf+skfuzzy": fp and sk}
    for k in PEER_KEYS:
        v = res["peers_us"][k]
        assert _positive(v) if expected[k] else v is None, (k, v)
    for name, v in res["ratios"].items():
        peer = name.split("/")[0]
        assert _positive(v) if expected[peer] else v is None, (name, v)
    assert "filterpy_ukf/ukf" in res["ratios"]
    for k in RUN_KEYS:
        if k == "run_40s_cold_nocache_s" and res["quick"]:
            assert res[k] is None and any("empty-cache" in n for n in res["notes"])
        else:
            assert _positive(res[k]), (k, res[k])
    for k in MACHINE_KEYS:
        assert k in res["machine"]
    assert res["machine"]["cores"] >= 1
    assert set(res["targets"]) >= {"ukf", "aukf", "fuzzy", "fsmc+aukf", "run_40s_warm_s",
                                   "run_40s_cold_s"}
