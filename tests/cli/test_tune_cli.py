"""`shaketable tune` from the command line: bad options as one-line errors, and one tiny tuning
whose fragment `run --config` takes (five half-second runs)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.parametrize("args, expected", [
    (["--controller", "lqr"], "--controller 'lqr' is unknown; expected one of pid, smc, fsmc"),
    (["--controller", "pid", "--estimator", "kf"], "--estimator 'kf' is unknown"),
    (["--controller", "pid", "--budget", "3"], "--budget 3: expected at least the population"),
    (["--controller", "pid", "--population", "2"], "--population 2: expected at least 5"),
    (["--controller", "pid", "--workers", "0"], "--workers 0: expected at least 1"),
    (["--controller", "pid", "--structure", "heavy"], "--structure 'heavy' is unknown"),
    (["--controller", "pid", "--duration", "-1"], "--duration -1.0: expected a positive"),
    (["--controller", "pid", "--scenario", "nowhere.toml"], "--scenario 'nowhere.toml' not found"),
    (["--controller", "pid", "--evaluate", "none.toml"], "--evaluate 'none.toml' not found"),
    (["--controller", "pid", "--records", "99"], "--records 99: expected 1-24"),
    (["--controller", "pid", "--plant-draws", "0"], "--plant-draws 0: expected 1-3"),
    (["--controller", "fsmc", "--observer", "dob"], "observer 'dob' has no declared free"),
])
def test_bad_options_are_one_line_errors(cli_in_process, args, expected):
    r = cli_in_process("tune", *args)
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and expected in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_a_scenario_without_a_tuning_table_is_refused(cli_in_process, tmp_path):
    from importlib import resources

    text = (resources.files("shaketable") / "data" / "scenario.toml").read_text()
    scen = tmp_path / "scenario.toml"
    scen.write_text(text[:text.index("[tuning]")])
    r = cli_in_process("tune", "--controller", "smc", "--scenario", str(scen))
    assert r.returncode == 2 and "has no [tuning] table" in r.stderr


@pytest.mark.slow
def test_an_error_through_the_real_entry_point_is_one_line():
    r = subprocess.run([sys.executable, "-m", "shaketable.cli.main", "tune", "--controller",
                        "pid", "--budget", "0"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.startswith("error: --budget 0") and r.stderr.count("\n") == 1


@pytest.mark.slow
def test_a_tiny_tuning_writes_a_fragment_run_takes(cli_in_process, tmp_path):
    import tomllib
    from importlib import resources

    from shaketable.sim.config import load_config

    out = tmp_path / "tune"
    scen = tmp_path / "scenario.toml"
    scen.write_text((resources.files("shaketable") / "data" / "scenario.toml").read_text())
    r = cli_in_process("tune", "--controller", "pid", "--records", "1", "--plant-draws", "1",
                       "--structure", "bare", "--duration", "0.5", "--budget", "5",
                       "--population", "5", "--workers", "1", "--out", str(out),
                       "--scenario", str(scen), "--record-in-scenario")
    assert r.returncode == 0, r.stderr
    record = json.loads((out / "tune.json").read_text())
    assert record["status"] == "complete" and record["evaluations"] == 5
    assert record["cases"]["records"] == ["northridge-mul009"]
    assert record["cases"]["runs_per_evaluation"] == 1
    runs = [h["runs"][0] for h in record["history"]]
    assert all(run["plant_seed"] == 101 and not run["structure"] for run in runs)
    # the start is the packaged bandwidth, and the best is never worse than the start
    assert record["start"] == {"pid.bandwidth_hz": 5.0}
    assert record["objective_tuned"] <= record["objective_start"]
    assert record["objective_start"] == record["history"][0]["cost"]
    cfg = load_config(out / "tuned_pid.toml")
    assert cfg.pid.bandwidth_hz == record["gains"]["pid.bandwidth_hz"]
    assert "status = \"complete\"" in (out / "tuned_pid.toml").read_text()
    assert "5/5 evaluations" in r.stderr
    recorded = tomllib.loads(scen.read_text())["tuning"]["result"]["pid"]
    assert recorded["gains"] == record["gains"] and recorded["status"] == "complete"
    # measured again on the same cases, start and tuned gains give the same objectives
    r = cli_in_process("tune", "--controller", "pid", "--records", "1", "--plant-draws", "1",
                       "--structure", "bare", "--duration", "0.5", "--workers", "1", "--out",
                       str(out), "--evaluate", str(out / "tuned_pid.toml"))
    assert r.returncode == 0, r.stderr
    again = json.loads((out / "evaluation.json").read_text())
    assert again["start"]["objective"] == record["objective_start"]
    assert again["tuned"]["objective"] == record["objective_tuned"]
    # the evaluation joins the tuning it measured in the folder, which stays this tool's
    assert sorted(p.name for p in out.iterdir()) == [".shaketable", "evaluation.json",
                                                     "tune.json", "tuned_pid.toml"]


def test_tune_out_naming_a_file_or_a_foreign_folder_is_refused_before_the_work(
        cli_in_process, tmp_path, monkeypatch):
    from shaketable.studies import tuning_objective

    def no_work(*args, **kwargs):
        raise AssertionError("the references were prepared before --out was checked")

    monkeypatch.setattr(tuning_objective, "prepare_references", no_work)
    thesis = tmp_path / "thesis"
    thesis.mkdir()
    (thesis / "notes.txt").write_text("precious\n")
    f = tmp_path / "afile"
    f.write_text("mine\n")
    for out, words in ((thesis, "notes.txt"), (f, "is a file")):
        r = cli_in_process("tune", "--controller", "pid", "--out", str(out))
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert r.stderr.startswith("error: --out ") and words in r.stderr
    assert sorted(p.name for p in thesis.iterdir()) == ["notes.txt"]
    assert f.read_text() == "mine\n"
