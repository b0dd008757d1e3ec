"""A run without faults gets the no-fault arrays' class (no fault injection compiled into its
loop). What a first run compiles is judged on the empty-cache runs of test_compile_ahead.py."""

from __future__ import annotations

import numpy as np

from shaketable.sim.faults import FaultArrays, NoFaults, fault_arrays, parse_fault


def test_a_run_without_faults_gets_no_fault_arrays_class() -> None:
    from shaketable.sim.config import load_config

    cfg = load_config()
    none = fault_arrays([], cfg, np.random.default_rng(0), 1e-3)
    some = fault_arrays([parse_fault("freeze:linear_encoder@1")], cfg,
                        np.random.default_rng(0), 1e-3)
    assert type(none) is NoFaults and type(some) is FaultArrays
    assert none.seed == some.seed  # the stream is drawn the same either way

