"""The fault study of `compare --faults`: its rows, its table, who survives what, its settings."""

from __future__ import annotations

import pytest

from shaketable.errors import ConfigError
from shaketable.report.fault_table import fault_section, survival
from shaketable.sim.config import load_config
from shaketable.studies.fault_study import FaultStudySpec, run_fault_study
from shaketable.studies.scenarios import load_scenario


@pytest.mark.slow
def test_a_short_study_says_who_survives_a_frozen_linear_encoder():
    spec = FaultStudySpec(duration_s=7.0, faults=("freeze:linear_encoder@5",),
                          configs=("pid+none", "pid+aukf"))
    study = run_fault_study(spec, load_config(), q0_factor=1.0)
    rows = {(r["fault"], r["config"]): r for r in study["rows"]}
    assert len(rows) == 4
    raw = rows[("freeze:linear_encoder@5", "PID+NONE")]
    fused = rows[("freeze:linear_encoder@5", "PID+AUKF")]
    # the raw encoder feedback follows the frozen reading to the limit switch; the filters
    # isolate it at once and the shaft encoder stands in
    assert raw["safety_stop"] == "limit switch" and raw["isolated_after_s"] is None
    assert fused["safety_stop"] is None and fused["isolated_after_s"] < 0.5
    assert fused["ratio"] < 3.0 < raw["ratio"]
    (line,) = survival(study)
    assert line.startswith("- `freeze:linear_encoder@5`: survived by PID+AUKF; lost by PID+NONE")
    section = "\n".join(fault_section(study))
    assert "| freeze:linear_encoder@5 | PID+AUKF |" in section and "Q = 1 x" in section


def test_the_packaged_scenario_holds_the_documented_list():
    spec = load_scenario().fault_study
    assert spec.motion == "northridge-mul009" and spec.duration_s == 30.0
    assert {"dropout:camera@5+10", "freeze:linear_encoder@5", "bias:accelerometer@5+10=0.1g",
            "saturate:accelerometer@5=0.05g", "spikes:linear_encoder@5+10=5"} == set(spec.faults)
    assert "fsmc+aukf" in spec.configs


@pytest.mark.parametrize(("table", "needle"), [
    ('faults = ["melt:camera@1"]', "melt"),
    ('configs = ["fsmc+kalman"]', "fsmc+kalman"),
    ("duration_s = -1", "duration_s"),
    ("faults = []", "at least one fault"),
    ("colour = 1", "colour"),
])
def test_bad_fault_study_settings_are_one_line_errors(tmp_path, table, needle):
    scen = tmp_path / "s.toml"
    scen.write_text('[records.kobe]\npeer_file = "K.AT2"\n[configs.PID]\ncontroller = "pid"\n'
                    f"[fault_study]\n{table}\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(scen)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
