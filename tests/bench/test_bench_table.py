"""`shaketable bench`'s human output: 80 columns without truncation, a named verdict column,
the compilation line only with the kernels it names. The figures are made up: this is the
format, the measurement has its own test."""

from __future__ import annotations

import copy
import io

from shaketable.bench import TARGETS
from shaketable.cli.bench import _ROWS, WIDTH, render

STEPS = {key: 1.0 + i for i, (_, where, key, _) in enumerate(_ROWS) if where}
RESULT = {
    "step_us": STEPS,
    "peers_us": {"filterpy_ukf": 1165.9, "filterpy_ekf": 48.8, "skfuzzy": 107356.4,
                 "filterpy_ukf+skfuzzy": 116532.9},
    "run_40s_cold_s": 13.25, "run_40s_cold_nocache_s": None, "run_40s_warm_s": 0.5,
    "compile_s": {"total": 0, "kernels_compiled": 0, "top_self": {}, "compiles": {}},
    "notes": ["quick: the empty-cache start was not measured (run without --quick)"],
    "machine": {"cpu": "AMD EPYC", "cores": 2, "load_avg_1_5_15": [1.0, 1.0, 1.0],
                "python": "3.11.7", "numpy": "2.4.6", "numba": "0.68.1", "scipy": "1.17.1",
                "filterpy": "2.0.0", "skfuzzy": "0.5.0"},
}


def _render(res: dict) -> str:
    out = io.StringIO()
    render(res, file=out)
    return out.getvalue()


def test_the_table_fits_80_columns_untruncated_with_a_named_verdict():
    text = _render(RESULT)
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= WIDTH == 80
    assert "…" not in text and "..." not in text
    header = next(line for line in lines if "measurement" in line)
    assert "verdict" in header
    for label, *_ in _ROWS:  # every measurement by its whole name
        assert any(line.startswith(f"│ {label} ") for line in lines), label
    assert "FilterPy UKF+skfuzzy" in text and "116,533 us" in text
    # the verdicts are the targets' (made-up figures against the real targets)
    warm = next(line for line in lines if line.startswith("│ 40 s run, warm "))
    assert ("met" if TARGETS["run_40s_warm_s"][0] >= 0.5 else "missed") in warm
    assert "n/a" in next(line for line in lines if "no cache" in line and "│" in line)


def test_the_compile_line_names_kernels_or_is_left_out():
    assert "most self time" not in _render(RESULT)
    assert "empty-cache compile" not in _render(RESULT)
    res = copy.deepcopy(RESULT)
    res["compile_s"] = {"total": 19.3, "kernels_compiled": 94,
                        "top_self": {"shaketable.estimators.ukf.ukf_step": 4.2},
                        "compiles": {"shaketable.estimators.ukf.ukf_step": 1}}
    line = next(line for line in _render(res).splitlines() if "empty-cache" in line)
    assert line == "empty-cache compile: 19.3 s over 94 compilations; most self time: " \
                   "ukf_step 4.2 s"


def test_a_first_use_that_fails_is_a_bench_error_naming_its_last_line(tmp_path):
    import pytest

    from shaketable.bench.cold import BenchError, first_use

    with pytest.raises(BenchError, match=r"`shaketable run --controller lqr` failed \(exit 2\):"
                                         r".*controller 'lqr'"):
        first_use(["run", "--controller", "lqr"])
