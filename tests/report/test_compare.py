"""A shortened comparison end to end: every table, figure and file, with finite numbers."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

CONFIGS = {"PID", "FSMC+EKF", "FSMC+UKF", "FSMC+AEKF", "FSMC+AUKF",
           "FSMC+AUKF, paper's load feedback", "FSMC+AUKF+DOB", "TVC"}
# the lab's rows on an iterated drive: a row each, no control-step cost of their own
ITERATED = {"TVC + iterated drive", "FSMC+AUKF + iterated drive"}


@pytest.mark.slow
def test_short_comparison_produces_every_output(tmp_path, kobe_at2, cli_in_process):
    # The packaged scenario on 5 s of each record, its chattering window moved inside them
    # (with the 2 s lead-in the records end at 7 s; Table 6's 10-15 s would be empty).
    from importlib.resources import files

    text = files("shaketable.data").joinpath("scenario.toml").read_text()
    assert "window_s = [10.0, 15.0]" in text
    scenario = tmp_path / "scenario.toml"
    scenario.write_text(text.replace("window_s = [10.0, 15.0]", "window_s = [3.0, 6.5]"))
    out = tmp_path / "cmp"
    p = cli_in_process("compare", "--records", str(kobe_at2.parent), "--scenario",
                       str(scenario), "--seeds", "1", "--duration", "5", "--jobs", "1",
                       "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    rows = data["rows"]
    cases = {(r["motion"], r["structure"], r["config"]) for r in rows}
    for motion in ("kobe", "chalfant"):
        for structure in (False, True):
            assert {(motion, structure, c) for c in CONFIGS | ITERATED} <= cases
    for r in rows:
        assert r["seeds"] == 1
        for key in ("rmse_displacement_mm", "rmse_velocity_mm_s", "rmse_acceleration_m_s2"):
            assert math.isfinite(r[key]) and r[key] > 0, (r["config"], key)
            assert r[f"{key}_std"] == 0.0
    chat = data["chattering"]
    assert chat["smc"] > 0 and chat["fsmc"] > 0 and math.isfinite(chat["reduction_pct"])
    assert set(data["cost_us"]) == CONFIGS and all(v > 0 for v in data["cost_us"].values())
    for name in ("report.md", "report.html", "results.json"):
        assert (out / name).is_file()
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 8  # Figures 3-6 and four spectra, embedded
    md = (out / "report.md").read_text()
    for heading in ("Table 4", "Table 5", "Table 6", "Table 7", "agree", "lab's practice"):
        assert heading in md
    assert "## Table 6: chattering of the supervisory command, 3-6.5 s" in md
    assert "nan" not in md.lower().replace("nan/", "")


@pytest.mark.slow
def test_comparison_without_records_says_so(tmp_path, cli_in_process):
    # Without --records the built-in stand-ins are used, and said so (an empty --records
    # folder is an error instead: tests/cli/test_results_folders.py). What is judged is the
    # records' resolution: the least comparison that has one, without a filter.
    scen = tmp_path / "s.toml"
    scen.write_text(
        '[run]\nduration_s = 3.0\nseeds = 1\n'
        '[records.kobe]\npeer_file = "RSN1106_KOBE_KJM000.AT2"\nfallback = "kobe"\n'
        '[records.chalfant]\npeer_file = "RSN558_CHALFANT.A_A-ZAK270.AT2"\n'
        '[configs.PID]\ncontroller = "pid"\nestimator = "none"\n'
        '[chattering]\nrecord = "kobe"\nestimator = "none"\nwindow_s = [1.0, 2.0]\n'
        'controllers = ["smc"]\n'
        '[filters]\nr0_factor = 10.0\nq0_factor = 0.1\n')
    p = cli_in_process("compare", "--scenario", str(scen), "--jobs", "1",
                       "--out", str(tmp_path / "o"), "--json")
    assert p.returncode == 0, p.stderr
    assert p.stderr.startswith("warning: no --records folder given")
    data = json.loads(p.stdout)
    notes = " ".join(data["notes"])
    assert "RSN1106_KOBE_KJM000.AT2 absent" in notes and "built-in 'kobe'" in notes
    assert "RSN558_CHALFANT.A_A-ZAK270.AT2 absent" in notes
    assert {r["motion"] for r in data["rows"]} == {"kobe"}


@pytest.mark.slow
def test_bad_scenario_key(tmp_path):
    scen = tmp_path / "s.toml"
    scen.write_text("[run]\nsedes = 3\n")
    p = subprocess.run([sys.executable, "-m", "shaketable.cli.main", "compare", "--scenario",
                        str(scen)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "sedes" in p.stderr and len(p.stderr.splitlines()) == 1
