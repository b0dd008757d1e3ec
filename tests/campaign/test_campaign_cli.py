"""``shaketable campaign`` on a local cluster: the JSON contract, the store, resume, failures
kept, the report, and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("distributed")

from shaketable.sim.runner import CONTROLLERS, PAPER_ESTIMATORS


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shaketable.cli.main", "campaign", *args],
                          capture_output=True, text=True, timeout=timeout)


def _record(path, freq_hz: float = 1.5, seconds: float = 4.0) -> None:
    """A two-column record (time s, acceleration g): a tapered sine."""
    t = np.arange(0, seconds, 0.01)
    a = 0.05 * np.sin(2 * np.pi * freq_hz * t) * np.sin(np.pi * t / seconds) ** 2
    path.write_text("\n".join(f"{ti:.3f} {ai:.6e}" for ti, ai in zip(t, a, strict=True)))


@pytest.mark.slow
def test_campaign_stores_every_run_resumes_and_keeps_failures(tmp_path, cli_in_process):
    recs = tmp_path / "records"
    recs.mkdir()
    _record(recs / "slow.txt", 1.0)
    _record(recs / "fast.txt", 2.5)
    (recs / "broken.txt").write_text("0 0\n0.01 abc\n")  # unreadable: its runs must fail
    out = tmp_path / "camp"
    args = ["--records", str(recs), "--configs", "pid+none,fsmc+ekf", "--seeds", "3",
            "--workers", "1", "--out", str(out), "--json"]
    p = cli_in_process("campaign", *args)
    assert p.returncode == 1, p.stderr  # failures make the exit code non-zero
    s = json.loads(p.stdout)
    assert set(s) >= {"runs_total", "runs_run", "runs_skipped", "failures", "store"}
    assert s["runs_total"] == 18 and s["runs_run"] == 12 and s["failures"] == 6
    assert "broken" in p.stderr
    failures = list((out / "failures").glob("*.json"))
    assert len(failures) == 6
    first = json.loads(failures[0].read_text())
    assert first["config"]["record"] == "broken" and first["error"]

    from shaketable.campaign.store import ResultStore

    # the store's reader unifies the runs' schemas (a PID run has no estimation columns);
    # pyarrow's ParquetDataset takes the first file's, so the columns hung on the key order
    table = ResultStore(out).read()
    assert len(table) == 12 and table["run_key"].is_unique
    assert set(table["config"]) == {"PID+NONE", "FSMC+EKF"}
    for col in ("record", "controller", "estimator", "structure", "seed", "duration_s",
                "scale_factor", "twin_options", "config_digest", "rmse_acceleration_m_s2",
                "est_rmse_displacement_mm", "command_rms", "safety_stop"):
        assert col in table.columns, col
    assert table["rmse_acceleration_m_s2"].gt(0).all()

    md = (out / "report.md").read_text()
    assert "Paired differences" in md and "FSMC+EKF" in md
    assert (out / "errors-by-configuration-bare.png").stat().st_size > 1000

    (recs / "broken.txt").unlink()  # the rerun retries nothing that is done
    p = cli_in_process("campaign", *args)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    assert s["runs_total"] == 12 and s["runs_run"] == 0 and s["runs_skipped"] == 12


def test_factorial_expands_every_controller_with_every_estimator():
    from shaketable.campaign.definition import build
    from shaketable.campaign.runs import expand

    defn = build({"records": ["kobe"], "factorial": True, "seeds": 2, "duration_s": 2.0})
    runs = expand(defn)
    assert {(r.controller, r.estimator) for r in runs} == {
        (c, e) for c in CONTROLLERS for e in PAPER_ESTIMATORS}
    assert len(runs) == len(CONTROLLERS) * len(PAPER_ESTIMATORS) * 2
    assert len({r.key for r in runs}) == len(runs)


def test_run_keys_are_deterministic_and_ignore_display_names():
    from dataclasses import replace

    from shaketable.campaign.definition import build
    from shaketable.campaign.runs import expand

    settings = {"records": ["kobe"], "configs": "pid,fsmc+aukf", "seeds": 2, "duration_s": 3.0}
    a, b = expand(build(settings)), expand(build(settings))
    assert [r.key for r in a] == [r.key for r in b]
    r = a[0]
    assert replace(r, config="renamed", record="x", keep_signals=True).key == r.key
    for change in ({"seed": 9}, {"duration_s": 4.0}, {"structure": True},
                   {"config_digest": "other"}, {"twin_options": {"twin": "ideal"}}):
        assert replace(r, **change).key != r.key, change


def test_store_writes_a_run_once_even_when_written_twice(tmp_path):
    from shaketable.campaign.store import ResultStore

    store = ResultStore(tmp_path).create()
    store.write_result({"run_key": "k1", "config": "A", "m": 1.0, "safety_stop": ""})
    store.write_result({"run_key": "k1", "config": "A", "m": 1.0, "safety_stop": ""})
    store.write_result({"run_key": "k2", "config": "B", "extra": [1.0, 2.0]})
    df = store.read()
    assert sorted(df["run_key"]) == ["k1", "k2"] and "extra" in df.columns
    assert store.done_keys() == {"k1", "k2"}


def test_a_stored_result_that_does_not_hold_its_run_is_computed_again(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from shaketable.campaign.engine import pending_runs
    from shaketable.campaign.store import ResultStore

    store = ResultStore(tmp_path).create()
    store.write_result({"run_key": "good", "m": 1.0})
    (store.results_dir / "garbage.parquet").write_bytes(b"\x00not parquet at all")
    (store.results_dir / "empty.parquet").write_bytes(b"")
    pq.write_table(pa.Table.from_pylist([{"run_key": "good", "m": 2.0}]),
                   store.results_dir / "other.parquet")  # another run's row
    pq.write_table(pa.table({"run_key": pa.array([], pa.string())}),
                   store.results_dir / "norows.parquet")
    assert store.done_keys() == {"good"}
    assert list(store.read()["run_key"]) == ["good"]  # the report reads, no ArrowInvalid

    class Spec:
        def __init__(self, key):
            self.key = key

    runs = [Spec(k) for k in ("good", "garbage", "empty", "other", "norows")]
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert [r.key for r in pending_runs(runs, store)] == ["garbage", "empty", "other",
                                                              "norows"]
    said = err.getvalue().splitlines()
    assert len(said) == 4 and all("computed again" in line for line in said), said
    assert any("empty.parquet: not a readable Parquet file" in line for line in said)
    assert any("other.parquet: the row of run 'good'" in line for line in said)
    assert sorted(p.name for p in store.results_dir.iterdir()) == ["good.parquet"]




@pytest.mark.parametrize(("args", "needle"), [
    (["--suite", "fema-nearfield"], "fema-nearfield"),
    (["--suite", "fema-farfield", "--configs", "pid+kalman"], "pid+kalman"),
    (["--suite", "fema-farfield", "--seeds", "0"], "seeds = 0"),
    (["--suite", "fema-farfield", "--workers", "0"], "--workers 0"),
    (["--records", "/nonexistent/records"], "/nonexistent/records"),
    (["--configs", "pid"], "--records DIR or --suite NAME"),
    (["--suite", "fema-farfield", "--structure", "upside-down"], "upside-down"),
    (["--suite", "fema-farfield", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers"),
    (["--suite", "fema-farfield", "--twin", "bogus"], "bogus"),
])
@pytest.mark.slow
def test_bad_input_is_one_line(args, needle, tmp_path, cli_in_process):
    p = cli_in_process("campaign", *args, "--out", str(tmp_path / "o"))
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: ") and len(p.stderr.splitlines()) == 1, p.stderr
    assert needle in p.stderr


def test_campaign_out_naming_a_file_is_refused_before_the_runs(tmp_path, cli_in_process):
    f = tmp_path / "notes.txt"
    f.write_text("mine\n")
    p = cli_in_process("campaign", "--suite", "fema-farfield", "--out", str(f))
    assert p.returncode == 2 and len(p.stderr.splitlines()) == 1, p.stderr
    assert p.stderr.startswith("error: --out ") and "is a file" in p.stderr
    assert f.read_text() == "mine\n"


def test_campaign_out_holding_foreign_files_is_refused_before_the_cluster(
        tmp_path, cli_in_process, monkeypatch):
    from shaketable.campaign import engine

    def no_cluster(*args, **kwargs):
        raise AssertionError("the cluster started before --out was checked")

    monkeypatch.setattr(engine, "execute", no_cluster)
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("precious\n")
    for definition, words in ((None, "no campaign.json"), ("not json", "is not JSON"),
                              ('{"records": [], "configs": []}', "not part of a campaign")):
        if definition is not None:
            (out / "campaign.json").write_text(definition)
        p = cli_in_process("campaign", "--suite", "fema-farfield", "--out", str(out))
        assert p.returncode == 2 and len(p.stderr.splitlines()) == 1, p.stderr
        assert p.stderr.startswith("error: --out ") and words in p.stderr, p.stderr
        assert "chapter1.tex" in p.stderr
    assert sorted(x.name for x in out.iterdir()) == ["campaign.json", "chapter1.tex"]
    assert (out / "chapter1.tex").read_text() == "precious\n"


def test_a_campaign_store_is_accepted_for_resuming(tmp_path):
    from shaketable.campaign.store import ResultStore, check_store_target

    out = tmp_path / "c"
    store = ResultStore(out).create()
    store.write_definition('{"records": ["a.AT2"], "configs": ["pid+none"]}\n')
    for name in ("report.md", "report.html", "summary.json", "means.png"):
        (out / name).write_text("")
    assert check_store_target(out) == out
    assert check_store_target(tmp_path / "new") == tmp_path / "new"


@pytest.mark.slow
def test_bad_input_through_the_real_entry_point(tmp_path):
    # The cases above run in-process; a fresh interpreter is where stray import-time output
    # on stderr would show.
    p = _cli("--suite", "fema-nearfield", "--out", str(tmp_path / "o"), timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("error: ") and len(p.stderr.splitlines()) == 1, p.stderr
    assert "fema-nearfield" in p.stderr


@pytest.mark.slow
def test_plant_draws_and_twin_options_reach_a_simulate_that_takes_them(monkeypatch):
    """Once simulate() gains plant_seed and twin, the campaign passes them (checked here with a
    stand-in of that signature wrapping today's simulate)."""
    import shaketable.sim.runner as runner
    from shaketable.campaign.definition import build
    from shaketable.campaign.references import prepare
    from shaketable.campaign.runs import expand
    from shaketable.campaign.task import run_task
    from shaketable.sim.config import load_config

    seen = []
    real = runner.simulate

    def simulate(reference, cfg, *, plant_seed=None, twin="realistic", **kw):
        seen.append((plant_seed, twin))
        return real(reference, cfg, **kw)

    monkeypatch.setattr(runner, "simulate", simulate)
    defn = build({"records": ["kobe"], "configs": "pid", "seeds": 1, "duration_s": 2.0,
                  "plant_draws": 2, "twin": {"twin": "ideal"}})
    runs = expand(defn)
    assert [r.plant_seed for r in runs] == [0, 1] and runs[0].key != runs[1].key
    cfg = load_config()
    ref = prepare(runs[0], cfg)
    rows = [run_task(r, ref, cfg) for r in runs]
    assert all("row" in r for r in rows), rows
    assert seen == [(0, "ideal"), (1, "ideal")]
    assert [r["row"]["plant_seed"] for r in rows] == [0, 1]
    assert json.loads(rows[0]["row"]["twin_options"]) == {"twin": "ideal"}
