"""compare's lab rows: TVC, TVC + iterated drive, FSMC+AUKF + iterated drive.

The end-to-end tests run small comparisons (one record, one seed, a few seconds, the ideal twin)
and check that the iterated rows really played an iterated drive: the stored drive differs from
the record, it was iterated on seeds apart from the evaluation's, and the row's acceleration
error is below the iteration's first pass. The others are fast checks of the pieces.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shaketable.campaign.iteration import DriveResult
from shaketable.campaign.runs import RunSpec
from shaketable.campaign.store import ResultStore
from shaketable.lab.drive_file import Drive, Triple

LAB_ROWS = ("TVC", "TVC + iterated drive", "FSMC+AUKF + iterated drive")

SCENARIO = """
[run]
duration_s = 8.0
seeds = 1
[records.kobe]
peer_file = "RSN1106_KOBE_KJM000.AT2"
fallback = "kobe"
[configs.TVC]
controller = "tvc"
estimator = "none"
[configs."TVC + iterated drive"]
controller = "tvc"
estimator = "none"
drive = "iterated"
[configs."FSMC+AUKF + iterated drive"]
controller = "fsmc"
estimator = "aukf"
drive = "iterated"
[chattering]
record = "kobe"
estimator = "none"
window_s = [2.0, 5.0]
controllers = ["smc"]
[filters]
r0_factor = 10.0
q0_factor = 0.1
[iteration]
seed = 1000
levels = [1.0]
iterations = 3
identify_s = 20.0  # a short identification: the ideal twin is coherent with 8 averages
"""


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def scheduler():
    """One local cluster of one worker for the comparisons of this module: it loads the
    compiled kernels once (that, not the runs, is most of a small comparison's time); a
    second worker would load them again for a few runs (campaigns on several workers are
    tests/campaign/test_distributed.py's)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def _compare(scenario_text: str, tmp_path: Path, scheduler: str, out: Path) -> dict:
    """run_comparison as `compare --twin ideal` calls it, on the module's cluster."""
    from shaketable.campaign.comparison import run_comparison
    from shaketable.studies.scenarios import load_scenario

    scen = tmp_path / "s.toml"
    scen.write_text(scenario_text)
    return run_comparison(load_scenario(scen), records_dir=None, seeds=None, duration_s=None,
                          n_procs=1, out_dir=out, progress=None, twin="ideal",
                          scheduler=scheduler)


@pytest.mark.slow
def test_small_compare_has_the_lab_rows_from_iterated_drives(tmp_path, scheduler):
    out = tmp_path / "cmp"
    data = _compare(SCENARIO, tmp_path, scheduler, out)
    rows = {(r["config"], r["structure"]): r for r in data["rows"]}
    for name in LAB_ROWS:
        for structure in (False, True):
            assert (name, structure) in rows, (name, structure)
    # an iterated drive per record x case x iterated configuration, iterated on its own seeds
    iterations = {(it["config"], it["structure"]): it for it in data["iterations"]}
    assert set(iterations) == {(n, s) for n in LAB_ROWS[1:] for s in (False, True)}
    for it in iterations.values():
        seeds = [h["seed"] for h in it["history"]]
        assert seeds[0] == 1000 and 0 not in seeds  # the evaluation seed is 0
        stored = ResultStore(out).read_drive(Path(it["drive_file"]).stem)
        d = stored.drive
        diff = np.max(np.abs(d.drive.a_m_s2 - d.target.a_m_s2))
        assert diff > 0.05 * np.max(np.abs(d.target.a_m_s2))  # the drive is not the record
    # on the ideal twin the iterated drive beats its own first pass, on the evaluation seed
    for structure in (False, True):
        it = iterations[("TVC + iterated drive", structure)]
        row = rows[("TVC + iterated drive", structure)]
        first = it["history"][0]["nrmse_acceleration_pct"]
        assert row["nrmse_acceleration_pct"] < 0.9 * first
        # ... and the record played as it is, by TVC
        assert row["nrmse_acceleration_pct"] < rows[("TVC", structure)]["nrmse_acceleration_pct"]
    md = (out / "report.md").read_text()
    assert "## The lab's practice beside the paper's" in md
    assert "TVC + iterated drive" in md and "first pass" in md
    # the cost table has no row of its own for an iterated drive (same control step)
    assert set(data["cost_us"]) == {"TVC"}


@pytest.mark.slow
def test_a_rerun_reuses_the_stored_drive_and_plays_it_identically(tmp_path, scheduler):
    # One iterated row, short: the second comparison finds the drive in the store and does
    # not iterate again (the file is untouched); its runs, redone, give the same numbers (the
    # drive and the runs are deterministic in their seeds).
    import shutil

    text = SCENARIO.replace("duration_s = 8.0", "duration_s = 6.0").replace(
        "identify_s = 20.0", "identify_s = 10.0")
    start, end = text.index("[configs.TVC]"), text.index("[chattering]")
    text = (text[:start] + '[configs."TVC + iterated drive"]\ncontroller = "tvc"\n'
            'estimator = "none"\ndrive = "iterated"\n' + text[end:])
    out = tmp_path / "cmp"
    first = _compare(text, tmp_path, scheduler, out)
    drives = sorted((out / "drives").glob("*.h5"))
    assert len(drives) == 2  # bare and structure
    stamps = [p.stat().st_mtime_ns for p in drives]
    shutil.rmtree(out / "results")  # the runs are redone, the drives are not
    second = _compare(text, tmp_path, scheduler, out)
    assert [p.stat().st_mtime_ns for p in sorted((out / "drives").glob("*.h5"))] == stamps
    assert second["outcome"]["runs_run"] == first["outcome"]["runs_run"] > 0
    rows = [{(r["config"], r["structure"]): r["rmse_acceleration_m_s2"] for r in res["rows"]}
            for res in (first, second)]
    assert rows[0] == rows[1]
    assert [it["history"] for it in first["iterations"]] == [
        it["history"] for it in second["iterations"]]


def _spec(**kw) -> RunSpec:
    base = dict(record="kobe", motion="kobe", motion_id="builtin:kobe", structure=False,
                config="TVC + iterated drive", controller="tvc", estimator="none", seed=0,
                duration_s=8.0, scale=None, r0_factor=10.0, q0_factor=0.1,
                config_digest="abc", twin_options={"twin": "ideal"},
                iteration={"seed": 1000, "levels": [1.0], "iterations": 3})
    return RunSpec(**{**base, **kw})


def test_keys_share_the_identification_and_the_drive_where_a_lab_would():
    a = _spec()
    # every seed of a record plays one drive; every record of a setup shares one identification
    assert _spec(seed=3).drive_key == a.drive_key and _spec(seed=3).key != a.key
    other = _spec(record="chalfant", motion="x.AT2", motion_id="sha1:1")
    assert other.identify_key == a.identify_key and other.drive_key != a.drive_key
    assert _spec(structure=True).identify_key != a.identify_key
    assert _spec(iteration={**a.iteration, "seed": 7}).drive_key != a.drive_key
    assert _spec(iteration={**a.iteration, "identify_s": 20.0}).identify_key != a.identify_key
    # the record's runs keep their keys (a store of earlier runs stays valid)
    plain = _spec(config="TVC", iteration={})
    assert plain.drive_key is None and plain.identify_key is None
    assert plain.key != a.key
    assert pickle.loads(pickle.dumps(a)) == a  # shipped to Dask workers


def test_store_keeps_an_iterated_drive(tmp_path):
    t = np.linspace(0, 1, 1000)
    target = Triple(np.sin(t), np.cos(t), -np.sin(t))
    res = DriveResult(Drive(target.scaled(1.1), target, {"target_name": "kobe", "seed": 1000}),
                      {"history": [{"pass": 0, "nrmse_acceleration_pct": 2.0}], "best_pass": 0})
    res = pickle.loads(pickle.dumps(res))
    store = ResultStore(tmp_path)
    assert store.read_drive("k") is None
    store.write_drive("k", res)
    back = store.read_drive("k")
    np.testing.assert_array_equal(back.drive.drive.a_m_s2, res.drive.drive.a_m_s2)
    assert back.summary == res.summary and back.drive.attrs["seed"] == 1000
    # the stored drive is a drive file `shaketable run --drive` plays
    from shaketable.lab.drive_file import read_drive

    assert read_drive(store.drive_path("k")).target_name == "kobe"


def _result(config: str, seed: int, acc: float, disp: float) -> dict:
    return {"job": {"record": "kobe", "motion": "kobe", "structure": False, "config": config,
                    "seed": seed, "scale": 0.3},
            "metrics": {"rmse_displacement_mm": disp, "rmse_velocity_mm_s": 1.0 + 0.01 * seed,
                        "rmse_acceleration_m_s2": acc},
            "safety_stop": None}


def test_report_says_when_tvc_with_iteration_beats_fsmc_aukf():
    from shaketable.report.compare_rows import aggregate
    from shaketable.report.verdicts import lab_statements

    rng = np.random.default_rng(0)
    results = []
    for seed in range(5):
        e = 0.01 * rng.standard_normal(4)
        results += [_result("TVC + iterated drive", seed, 0.10 + e[0], 0.30 + e[1]),
                    _result("FSMC+AUKF", seed, 0.20 + e[2], 0.10 + e[3])]
    lines = lab_statements(aggregate(results), results)
    assert len(lines) == 1
    assert "**TVC + iterated drive beats FSMC+AUKF** in acceleration RMSE" in lines[0]
    assert "FSMC+AUKF beats TVC + iterated drive in displacement RMSE" in lines[0]


@pytest.mark.parametrize(("extra", "needle"), [
    ('[configs.X]\ncontroller = "tvc"\nestimator = "none"\ndrive = "replayed"\n', "replayed"),
    ('[configs.X]\ncontroller = "tvc"\n[iteration]\nlevels = [0.25, 0.5]\n', "levels"),
    ('[configs.X]\ncontroller = "tvc"\n[iteration]\nlevels = [1.0]\nrepeats = 2\n', "repeats"),
    ('[configs.X]\ncontroller = "tvc"\n[iteration]\nidentify_s = 2\n', "identify_s"),
])
def test_bad_iteration_settings_are_one_line_errors(tmp_path, extra, needle, cli_in_process):
    scen = tmp_path / "s.toml"
    scen.write_text('[records.kobe]\npeer_file = "K.AT2"\nfallback = "kobe"\n' + extra)
    p = cli_in_process("compare", "--scenario", str(scen), "--out", str(tmp_path / "o"))
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and needle in p.stderr
    assert p.stderr.startswith("error:")


@pytest.mark.slow
def test_tracking_table_counts_the_stopped_seeds():
    """A run stopped by a limit switch stays in the means; the table says how many there are."""
    from shaketable.report.compare import tracking_table
    from shaketable.report.compare_rows import aggregate

    results = [_result("FSMC+AUKF", seed, 0.2, 0.1) for seed in range(3)]
    results[1]["safety_stop"] = "limit switch: table beyond +-30 mm"
    table = tracking_table(aggregate(results), False, {}, ["FSMC+AUKF"])
    assert "| FSMC+AUKF | 1 of 3 |" in table
    assert table.splitlines()[0].count("|") == table.splitlines()[2].count("|")
